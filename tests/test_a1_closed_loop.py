"""The A1 in closed loop with the simulated world (in-process): stand, trot, turn, approach and push.

``python tests/test_a1_closed_loop.py`` runs the longer benchmark: 10 s of standing, 20 s of trotting at
0.5 m/s while turning at 0.3 rad/s, a push, and the MPC's and the whole agent tick's times.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pytest

from protocol.geometry import face
from protocol.messages import RobotAllocation, RobotCommand, SpawnRequest
from robot_agent.a1.behaviour import A1Behaviour
from robot_agent.a1.description import a1_mjcf
from robot_agent.a1.kinematics import BodyState, RobotModel
from robot_agent.a1.leg_control import LegCommand
from robot_agent.a1.locomotion import BaseCommand, Locomotion, stand_command, walk_command
from simulator.simulation import Simulation

from worlds import scenario

START = (-2.0, 0.5, 0.0)


def _world(mass_kg: float = 4.0, mu: float = 0.3) -> Simulation:
    return Simulation(
        scenario(object={"mass": mass_kg}, terrain=[{"friction": mu, "region": [-20, 20, -20, 20]}])
    )


def _send(sim: Simulation, token: str, step: int, c: LegCommand) -> None:
    sim.apply_command(RobotCommand(
        robot_id="r1", step=step, command_token=token, q=tuple(c.q), dq=tuple(c.dq), kp=tuple(c.kp),
        kd=tuple(c.kd), tau=tuple(c.tau),
    ))  # fmt: skip


def walk(
    seconds: float, command: Callable[[float], BaseCommand], mu: float = 0.4
) -> tuple[np.ndarray, list[float]]:
    """Run the locomotion layer alone under ``command(t)``.

    Returns rows [t, x, y, z, roll, pitch, yaw, vx, vy, yaw rate] (k, 10) and each MPC update's time, s.
    """
    sim = _world(mu=mu)
    token = sim.add_robot(
        SpawnRequest(robot_id="r1", kind="a1", mjcf=a1_mjcf(), initial_pose=START, at_step=0)
    ).command_token
    model = RobotModel()
    loco = Locomotion(model.mass_kg, model.model.dof_damping[6:])
    rows, mpc_times = [], []
    solve = loco.mpc.solve

    def timed_solve(*args):
        t0 = time.perf_counter()
        out = solve(*args)
        mpc_times.append(time.perf_counter() - t0)
        return out

    loco.mpc.solve = timed_solve
    for step in range(round(seconds / sim.control_period_s)):
        s = sim.robot_state("r1")
        q, dq = np.array(s.joint_q), np.array(s.joint_dq)
        body: BodyState = model.update(np.array(s.base_position), np.array(s.base_quat),
                                       np.array(s.base_lin_vel), np.array(s.base_ang_vel), q, dq)  # fmt: skip
        t = step * sim.control_period_s
        _send(sim, token, step, loco.update(body, q, dq, command(t), sim.control_period_s))
        sim.advance()
        rows.append([t, *body.position, *body.rpy, *body.lin_vel[:2], body.ang_vel[2]])
    return np.array(rows), mpc_times


def _allocation(force_n: float, offset_m: float = 0.0) -> RobotAllocation:
    f = face((-0.4, 0.4, -0.3, 0.3), "-x")
    return RobotAllocation(robot_id="r1", active=True, face="-x", force_n=force_n,
                           direction_body=tuple(f.normal), contact_point_body=tuple(f.point(offset_m)),
                           contact_offset_m=offset_m)  # fmt: skip


def push(
    seconds: float, allocation: RobotAllocation | None, mass_kg: float = 4.0, mu: float = 0.3
) -> tuple[Simulation, list[str], list[float]]:
    """Run the registered A1 behaviour against a box; returns the world, the modes and each tick's time, s."""
    sim = _world(mass_kg, mu)
    reply = sim.add_robot(
        SpawnRequest(robot_id="r1", kind="a1", mjcf=a1_mjcf(), initial_pose=START, at_step=0)
    )
    behaviour = A1Behaviour(sim.world_info(), reply)
    modes, tick_times = [], []
    for step in range(round(seconds / sim.control_period_s)):
        state, obj = sim.robot_state("r1"), sim.object_state()
        t0 = time.perf_counter()
        d = behaviour.update(state, obj, allocation, sim.control_period_s)
        tick_times.append(time.perf_counter() - t0)
        modes.append(d.mode)
        _send(sim, reply.command_token, step, LegCommand(d.q, d.dq, d.kp, d.kd, d.tau))
        sim.advance()
    return sim, modes, tick_times


def test_it_stands_without_drifting() -> None:
    rows, _ = walk(3.0, lambda t: stand_command(np.array(START[:2]), 0.0))
    drift = np.linalg.norm(rows[:, 1:3] - START[:2], axis=1).max()
    assert drift < 0.02
    assert 0.25 < rows[-1, 3] < 0.30
    assert np.abs(rows[:, 4:6]).max() < 0.05  # roll and pitch


def test_it_trots_forward_on_command() -> None:
    v = 0.4
    rows, _ = walk(
        3.0, lambda t: walk_command(np.array([START[0] + v * t, START[1]]), 0.0, np.array([v, 0.0]), 0.0)
    )
    late = rows[rows[:, 0] > 1.5]
    assert np.mean(late[:, 7]) == pytest.approx(v, abs=0.05)
    assert np.abs(late[:, 2] - START[1]).max() < 0.05  # straight
    assert late[:, 3].min() > 0.22  # no fall, no sagging


def test_it_turns_on_command() -> None:
    rate = 0.5
    rows, _ = walk(3.0, lambda t: walk_command(np.array(START[:2]), rate * t, np.zeros(2), rate))
    late = rows[rows[:, 0] > 1.0]
    assert np.mean(late[:, 9]) == pytest.approx(rate, abs=0.08)
    assert rows[-1, 6] == pytest.approx(rate * 3.0, abs=0.2)
    assert np.linalg.norm(rows[-1, 1:3] - START[:2]) < 0.1  # on the spot


def test_without_an_allocation_it_stands_idle() -> None:
    sim, modes, _ = push(1.0, None)
    assert set(modes) == {"idle"}
    assert np.linalg.norm(np.array(sim.robot_state("r1").base_position[:2]) - START[:2]) < 0.02


def test_it_approaches_engages_and_pushes_a_light_box() -> None:
    sim, modes, _ = push(6.0, _allocation(15.0))  # 15 N against 11.8 N of friction
    assert modes[0] == "idle" and "approach" in modes and "engage" in modes and modes[-1] == "push"
    assert modes.index("approach") < modes.index("engage") < modes.index("push")
    pose = sim.object_state().pose
    assert pose[0] > 0.1  # the box moved forward
    assert abs(pose[1]) < 0.05 and abs(pose[2]) < 0.1  # pushed through its centre: straight
    assert sim.robot_state("r1").base_position[2] > 0.22  # still up


def test_an_off_centre_push_turns_the_object_and_the_robot_turns_with_it() -> None:
    sim, modes, _ = push(6.0, _allocation(15.0, offset_m=0.2))  # pushing +x left of the centre
    obj_yaw = sim.object_state().pose[2]
    assert obj_yaw < -0.2  # clockwise
    assert modes[-1] == "push"
    w, x, y, z = sim.robot_state("r1").base_quat
    robot_yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    assert robot_yaw == pytest.approx(obj_yaw, abs=0.15)


def benchmark() -> None:
    """The longer runs of issue 4, printed."""
    rows, _ = walk(10.0, lambda t: stand_command(np.array(START[:2]), 0.0))
    print(f"stand 10 s: max drift {np.linalg.norm(rows[:, 1:3] - START[:2], axis=1).max() * 100:.2f} cm, "
          f"final height {rows[-1, 3]:.3f} m")  # fmt: skip
    v, rate = 0.5, 0.3

    def trot_turn(t: float) -> BaseCommand:
        # the body-frame command v forward turned by the yaw rate: a circle of radius v / rate
        yaw = rate * t
        position = np.array(START[:2]) + (v / rate) * np.array([np.sin(yaw), 1 - np.cos(yaw)])
        return walk_command(position, yaw, v * np.array([np.cos(yaw), np.sin(yaw)]), rate)

    rows, mpc = walk(20.0, trot_turn)
    late = rows[rows[:, 0] > 2.0]
    v_des = v * np.stack([np.cos(rate * late[:, 0]), np.sin(rate * late[:, 0])], axis=1)
    err = np.linalg.norm(late[:, 7:9] - v_des, axis=1)
    print(f"trot 20 s at {v} m/s turning {rate} rad/s: velocity error mean {err.mean():.3f} m/s, "
          f"rms {np.sqrt(np.mean(err**2)):.3f}, yaw rate mean {late[:, 9].mean():.3f} rad/s, "
          f"min height {rows[:, 3].min():.3f} m")  # fmt: skip
    mpc_ms = np.array(mpc) * 1e3
    print(f"MPC update (condense + solve): median {np.median(mpc_ms):.3f} ms, "
          f"p99 {np.percentile(mpc_ms, 99):.3f} ms, {len(mpc_ms)} updates")  # fmt: skip
    sim, modes, ticks = push(10.0, _allocation(15.0))
    tick_ms = np.array(ticks) * 1e3
    print(f"push 15 N on a 4 kg box, mu 0.3, 10 s: box at {sim.object_state().pose}, final mode {modes[-1]}, "
          f"push from {modes.index('push') * 0.002:.2f} s")  # fmt: skip
    print(f"agent tick (A1Behaviour.update): median {np.median(tick_ms):.3f} ms, "
          f"p99 {np.percentile(tick_ms, 99):.3f} ms")  # fmt: skip


if __name__ == "__main__":
    benchmark()
