"""The pusher's behaviour, on its own and in closed loop with the simulated world (in-process)."""

from __future__ import annotations

import numpy as np
import pytest

from protocol.command_mac import CommandKey
from protocol.geometry import face
from protocol.messages import RobotAllocation, SpawnRequest
from robot_agent.pusher.behaviour import PUSHER
from robot_agent.pusher.control import PusherController
from robot_agent.pusher.description import PusherParams, pusher_mjcf
from simulator.simulation import Simulation

from helpers.worlds import scenario

FOOTPRINT = (-0.4, 0.4, -0.3, 0.3)


def _allocation(
    force_n: float, offset_m: float = 0.0, name: str = "-x", active: bool = True
) -> RobotAllocation:
    f = face(FOOTPRINT, name)
    return RobotAllocation(
        robot_id="r1",
        active=active,
        face=name,
        force_n=force_n if active else 0.0,
        direction_body=f.normal,
        contact_point_body=f.point(offset_m),
        contact_offset_m=offset_m,
    )


def _update(
    controller: PusherController,
    q: tuple[float, float, float],
    allocation: RobotAllocation | None,
    plate: tuple[float, float, float] = (0.0, 0.0, 0.0),
):
    return controller.update(
        np.array(q), np.zeros(3), np.array(plate), np.zeros(3), np.zeros(3), allocation, 0.002
    )


def test_without_allocation_it_holds_still_with_zero_force() -> None:
    out = _update(PusherController(FOOTPRINT), (-2.0, 1.0, 0.3), None)
    assert out.mode == "idle"
    np.testing.assert_allclose(out.tau, 0.0)


def test_with_an_allocation_it_drives_toward_the_pre_contact_pose() -> None:
    out = _update(PusherController(FOOTPRINT), (-2.0, 0.0, 0.0), _allocation(10.0))
    assert out.mode == "approach"
    assert out.tau[0] > 0 and abs(out.tau[1]) < 1e-9


def test_at_the_pre_contact_pose_it_engages_along_the_face_normal() -> None:
    reach = PusherParams().plate_reach_m
    controller = PusherController(FOOTPRINT)
    out = _update(controller, (-0.4 - reach - 0.15, 0.0, 0.0), _allocation(10.0))
    assert out.mode == "engage" and out.tau[0] > 0


def test_in_contact_it_presses_with_the_allocated_force() -> None:
    reach = PusherParams().plate_reach_m
    controller = PusherController(FOOTPRINT)
    q = (-0.4 - reach, 0.0, 0.0)
    for _ in range(30):  # 0.06 s: the contact flag is on the filtered press
        out = _update(controller, q, _allocation(10.0), plate=(-10.0, 0.0, 0.0))
    assert out.mode == "push" and out.in_contact
    assert out.tau[0] == pytest.approx(10.0)


@pytest.mark.parametrize("press_n", [6.0, 14.0])
def test_in_push_the_force_loop_makes_up_a_press_short_of_the_allocation_and_eases_an_excess(
    press_n: float,
) -> None:
    reach = PusherParams().plate_reach_m
    controller = PusherController(FOOTPRINT)
    q = (-0.4 - reach, 0.0, 0.0)
    for _ in range(100):  # 0.2 s: the filtered press settles at press_n
        out = _update(controller, q, _allocation(10.0), plate=(-press_n, 0.0, 0.0))
    assert out.mode == "push"
    # F = F_alloc + k_f (F_alloc - press), along the face normal (+x here)
    assert out.tau[0] == pytest.approx(10.0 + controller.gains.force_feedback * (10.0 - press_n))
    assert (out.tau[0] - 10.0) * (10.0 - press_n) > 0


def test_inactive_allocation_keeps_only_the_contact_preload() -> None:
    reach = PusherParams().plate_reach_m
    controller = PusherController(FOOTPRINT)
    q = (-0.4 - reach, 0.0, 0.0)
    for _ in range(30):
        out = _update(controller, q, _allocation(0.0, active=False), plate=(-1.5, 0.0, 0.0))
    assert out.tau[0] == pytest.approx(controller.gains.preload_n)


def test_a_press_dithering_around_the_threshold_does_not_toggle_the_contact() -> None:
    reach = PusherParams().plate_reach_m
    controller = PusherController(FOOTPRINT)
    q = (-0.4 - reach, 0.0, 0.0)
    for _ in range(30):
        _update(controller, q, _allocation(10.0), plate=(-1.5, 0.0, 0.0))
    flags, modes = [], []
    for tick in range(500):  # 1 s of the raw press dithering 0.2 N / 1.8 N around the 1 N threshold
        out = _update(controller, q, _allocation(10.0), plate=(-(0.2 if (tick // 5) % 2 else 1.8), 0.0, 0.0))
        flags.append(out.in_contact)
        modes.append(out.mode)
    assert all(flags) and set(modes) == {"push"}
    for _ in range(100):  # the object gone: contact ends within 0.2 s
        out = _update(controller, q, _allocation(10.0))
    assert not out.in_contact and out.mode == "engage"


def _closed_loop(force_n: float, offset_m: float, seconds: float, mass: float = 4.0, mu: float = 0.3):
    sim = Simulation(
        scenario(object={"mass": mass}, terrain=[{"friction": mu, "region": [-20, 20, -20, 20]}])
    )
    key = CommandKey.from_hex(
        sim.add_robot(
            SpawnRequest(
                robot_id="r1", kind="pusher", mjcf=pusher_mjcf(), at_step=0, initial_pose=(-1.5, 0.4, 0.0)
            )
        ).command_key
    )
    controller = PusherController(sim.world_info().footprint_about_p)
    allocation = _allocation(force_n, offset_m)
    modes = []
    every = PUSHER.control_every(sim.control_period_s)  # it decides at its kind's rate, as its agent does
    for step in range(round(seconds / sim.control_period_s)):
        if step % every:
            sim.advance()  # the motors hold its last command
            continue
        state, obj = sim.robot_state("r1"), sim.object_state()
        out = controller.update(
            np.array(state.joint_q),
            np.array(state.joint_dq),
            np.array(state.plate_force),
            np.array(obj.pose),
            np.array(obj.velocity),
            allocation,
            every * sim.control_period_s,
        )
        modes.append(out.mode)
        zeros = (0.0,) * 3
        command = key.sign(robot_id="r1", step=step, next_step=step + every, q=zeros, dq=zeros, kp=zeros,
                           kd=zeros, tau=tuple(out.tau))  # fmt: skip
        sim.apply_command(command)
        sim.advance()
    return sim, modes


def test_pusher_reaches_its_contact_point_and_pushes_the_object_forward() -> None:
    sim, modes = _closed_loop(force_n=25.0, offset_m=0.0, seconds=8.0)
    assert modes[0] == "approach" and modes[-1] == "push"
    pose = sim.object_state().pose
    assert pose[0] > 0.3  # 25 N against 11.8 N of friction
    assert abs(pose[2]) < 0.05  # pushed through the centre: it barely turns


def test_force_below_friction_does_not_move_the_object() -> None:
    sim, modes = _closed_loop(force_n=8.0, offset_m=0.0, seconds=4.0)
    x_pushed = sim.object_state().pose[0]  # after the contact's small impact
    for _ in range(500):
        sim.advance()  # the last command (8 N against 11.8 N of friction) keeps acting
    assert modes[-1] == "push"
    assert abs(sim.object_state().pose[0] - x_pushed) < 1e-3


def test_off_centre_push_turns_the_object() -> None:
    sim, _ = _closed_loop(force_n=25.0, offset_m=0.2, seconds=4.0)
    assert -1.0 < sim.object_state().pose[2] < -0.05  # pushing +x left of the centre turns it clockwise
