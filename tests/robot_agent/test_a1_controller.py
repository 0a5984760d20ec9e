"""The A1 behaviour's mode machine, fed with synthetic measurements (no simulation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from protocol.geometry import face
from protocol.messages import RobotAllocation
from robot_agent.a1.controller import A1Controller, A1Gains, push_reaction_n
from robot_agent.a1.mpc import GRAVITY_MPS2

FOOTPRINT = (-0.4, 0.4, -0.3, 0.3)
UPRIGHT = np.array([1.0, 0.0, 0.0, 0.0])


def _allocation(force_n: float = 10.0) -> RobotAllocation:
    f = face(FOOTPRINT, "-x")
    return RobotAllocation(robot_id="r1", active=True, face="-x", force_n=force_n,
                           direction_body=tuple(f.normal), contact_point_body=tuple(f.point(0.0)),
                           contact_offset_m=0.0)  # fmt: skip


def _tick(controller: A1Controller, base_xy, plate_x_n: float, object_pose=(0.0, 0.0, 0.0), allocation=None):
    return controller.update(
        np.array([*base_xy, 0.27]), UPRIGHT, np.zeros(3), np.zeros(3), controller.model.home_q, np.zeros(12),
        np.array([plate_x_n, 0.0, 0.0]), np.array(object_pose), np.zeros(3), allocation, 0.002,
    )  # fmt: skip


def _run(controller: A1Controller, seconds: float, *args, **kwargs):
    out = None
    for _ in range(round(seconds / 0.002)):
        out = _tick(controller, *args, **kwargs)
    return out


def test_it_settles_standing_before_acting_on_an_allocation() -> None:
    controller = A1Controller(FOOTPRINT)
    out = _tick(controller, (-2.0, 0.0), 0.0, allocation=_allocation())
    assert out.mode == "idle" and not out.fallen
    out = _run(controller, controller.gains.settle_s, (-2.0, 0.0), 0.0, allocation=_allocation())
    assert out.mode == "approach"


def test_contact_starts_the_push_losing_it_re_engages_and_a_moved_object_is_re_approached() -> None:
    controller = A1Controller(FOOTPRINT)
    touching = (-0.4 - controller.plate_reach_m, 0.0)
    out = _run(controller, 0.4, touching, -10.0, allocation=_allocation())
    assert out.mode == "push" and out.in_contact
    np.testing.assert_allclose(out.contact_point, [-0.4, 0.0])
    np.testing.assert_allclose(out.contact_normal, [1.0, 0.0])
    # the filtered press falls from 10 N under the off threshold, stays there off_after_s, then lost_after_s
    c = controller.gains.contact
    falls_s = c.filter_s * math.log(10.0 / c.off_n)
    out = _run(controller, falls_s + c.off_after_s + controller.gains.lost_after_s + 0.02, touching, 0.0,
               allocation=_allocation())  # fmt: skip
    assert out.mode == "engage" and not out.in_contact
    out = _tick(controller, touching, 0.0, object_pose=(0.0, 0.6, 0.0), allocation=_allocation())
    assert out.mode == "approach"


def test_losing_the_allocation_makes_it_stand_idle() -> None:
    controller = A1Controller(FOOTPRINT)
    touching = (-0.4 - controller.plate_reach_m, 0.0)
    _run(controller, 0.4, touching, -10.0, allocation=_allocation())
    assert _tick(controller, touching, -10.0).mode == "idle"


def test_a_fall_is_detected_and_reported() -> None:
    controller = A1Controller(FOOTPRINT)
    model = controller.model
    tilted = np.array([np.cos(0.6), np.sin(0.6), 0.0, 0.0])  # rolled 1.2 rad
    out = controller.update(np.array([0.0, 0.0, 0.2]), tilted, np.zeros(3), np.zeros(3), model.home_q,
                            np.zeros(12), np.zeros(3), np.zeros(3), np.zeros(3), None, 0.002)  # fmt: skip
    assert out.fallen and out.mode == "fallen" and out.force_limit_n == 0.0
    np.testing.assert_allclose(out.command.tau, 0.0)
    # it stays fallen even when the state looks fine again
    out = controller.update(np.array([0.0, 0.0, 0.27]), UPRIGHT, np.zeros(3), np.zeros(3), model.home_q,
                            np.zeros(12), np.zeros(3), np.zeros(3), np.zeros(3), None, 0.002)  # fmt: skip
    assert out.fallen


def test_a_plate_force_dithering_around_the_threshold_does_not_toggle_the_contact_or_the_push() -> None:
    controller = A1Controller(FOOTPRINT)
    touching = (-0.4 - controller.plate_reach_m, 0.0)
    out = _run(controller, 0.4, touching, -10.0, allocation=_allocation())
    assert out.mode == "push"
    flags, modes = [], []
    for tick in range(500):  # 1 s of the raw press at 0.1 N / 1.1 N, 10 ms each: around the 0.6 N threshold
        out = _tick(controller, touching, -(0.1 if (tick // 5) % 2 else 1.1), allocation=_allocation())
        flags.append(out.in_contact)
        modes.append(out.mode)
    assert all(flags) and set(modes) == {"push"}


def test_the_push_force_feedback_and_integral_make_up_a_shortfall() -> None:
    g = A1Gains()
    reaction, integral = push_reaction_n(30.0, 20.0, 0.0, True, g, 0.002)
    assert reaction == pytest.approx(30.0 + g.force_feedback * 10.0 + integral)
    assert integral == pytest.approx(g.force_integral_per_s * 10.0 * 0.002)
    for _ in range(2000):  # the shortfall persists: the integral grows to its bound
        reaction, integral = push_reaction_n(30.0, 20.0, integral, True, g, 0.002)
    assert integral == pytest.approx(g.max_force_integral_n)
    assert reaction == pytest.approx(30.0 + g.force_feedback * 10.0 + g.max_force_integral_n)
    # pressing too hard, it asks for less; out of contact, the integral does not wind up
    assert push_reaction_n(30.0, 40.0, 0.0, True, g, 0.002)[0] < 30.0 - 9.0
    assert push_reaction_n(30.0, 0.0, 5.0, False, g, 0.002)[1] == 5.0


def test_a_plate_force_short_of_the_allocation_makes_the_push_ask_the_mpc_for_more() -> None:
    controller = A1Controller(FOOTPRINT)
    touching = (-0.4 - controller.plate_reach_m, 0.0)
    mass = controller.model.mass_kg
    _run(controller, 0.4, touching, -20.0, allocation=_allocation(30.0))  # 10 N short for 0.1 s of push
    asked_n = -controller.last_base_command.reaction[0] * mass  # reaction state f_r / m = -F_r n / m
    assert controller.mode == "push" and asked_n > 30.0 + controller.gains.force_feedback * 10.0
    _run(controller, 0.4, touching, -40.0, allocation=_allocation(30.0))  # 10 N too much
    assert -controller.last_base_command.reaction[0] * mass < 30.0


def test_the_reported_force_limit_and_the_mpcs_friction_follow_the_friction_belief() -> None:
    controller = A1Controller(FOOTPRINT)
    weight_n = controller.model.mass_kg * GRAVITY_MPS2
    out = _tick(controller, (-2.0, 0.0), 0.0)
    default = controller.friction.params.mu_default
    assert out.force_limit_n == pytest.approx(controller.gains.push_share * default * weight_n)
    controller.friction.mu = 0.55  # as if learnt
    out = _tick(controller, (-2.0, 0.0), 0.0)
    assert out.force_limit_n == pytest.approx(controller.gains.push_share * 0.55 * weight_n, rel=1e-3)
    assert controller.locomotion.mpc.mu == pytest.approx(0.55, abs=0.011)


def test_gains_are_validated_with_the_fields_name() -> None:
    with pytest.raises(ValueError, match="standoff_m"):
        A1Gains(standoff_m=-0.1)


def test_a_plate_that_comes_off_in_push_closes_the_gap_at_the_regain_speed_not_the_admittance_crawl() -> None:
    controller = A1Controller(FOOTPRINT)
    g = controller.gains
    touching = (-0.4 - controller.plate_reach_m, 0.0)
    out = _run(controller, 0.4, touching, -10.0, allocation=_allocation(0.0))  # asked nothing: the preload
    assert out.mode == "push"
    _run(controller, 0.3, touching, -g.preload_n, allocation=_allocation(0.0))
    assert controller.last_base_command.velocity[0] < g.regain_speed_mps / 2  # pressing its preload: no rush
    out = _run(controller, 0.1, touching, 0.0, allocation=_allocation(0.0))  # the plate comes off
    assert out.mode == "push"
    assert controller.last_base_command.velocity[0] == pytest.approx(g.regain_speed_mps)
