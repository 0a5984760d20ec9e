"""The A1 behaviour's mode machine, fed with synthetic measurements (no simulation)."""

from __future__ import annotations

import numpy as np
import pytest

from protocol.geometry import face
from protocol.messages import RobotAllocation
from robot_agent.a1.controller import A1Controller, A1Gains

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
    out = _run(controller, controller.gains.lost_after_s + 0.02, touching, 0.0, allocation=_allocation())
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
    assert out.fallen and out.mode == "fallen"
    np.testing.assert_allclose(out.command.tau, 0.0)
    # it stays fallen even when the state looks fine again
    out = controller.update(np.array([0.0, 0.0, 0.27]), UPRIGHT, np.zeros(3), np.zeros(3), model.home_q,
                            np.zeros(12), np.zeros(3), np.zeros(3), np.zeros(3), None, 0.002)  # fmt: skip
    assert out.fallen


def test_gains_are_validated_with_the_fields_name() -> None:
    with pytest.raises(ValueError, match="standoff_m"):
        A1Gains(standoff_m=-0.1)
