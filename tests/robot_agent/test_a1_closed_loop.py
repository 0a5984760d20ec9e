"""The A1 in closed loop with the simulated world (in-process): stand, trot, turn, approach and push.

Longer runs: ``quadteam bench``'s MPC case (``quadteam/bench/mpc.py``), whose harness these tests share.
"""

from __future__ import annotations

import numpy as np
import pytest

from quadteam.bench.mpc import START, push, push_allocation, walk
from robot_agent.a1.locomotion import stand_command, walk_command

pytestmark = pytest.mark.slow


def test_it_stands_without_drifting() -> None:
    rows = walk(3.0, lambda t: stand_command(np.array(START[:2]), 0.0)).rows
    drift = np.linalg.norm(rows[:, 1:3] - START[:2], axis=1).max()
    assert drift < 0.02
    assert 0.25 < rows[-1, 3] < 0.30
    assert np.abs(rows[:, 4:6]).max() < 0.05  # roll and pitch


def test_it_trots_forward_on_command() -> None:
    v = 0.4
    rows = walk(
        3.0, lambda t: walk_command(np.array([START[0] + v * t, START[1]]), 0.0, np.array([v, 0.0]), 0.0)
    ).rows
    late = rows[rows[:, 0] > 1.5]
    assert np.mean(late[:, 7]) == pytest.approx(v, abs=0.05)
    assert np.abs(late[:, 2] - START[1]).max() < 0.05  # straight
    assert late[:, 3].min() > 0.22  # no fall, no sagging


def test_it_turns_on_command() -> None:
    rate = 0.5
    rows = walk(3.0, lambda t: walk_command(np.array(START[:2]), rate * t, np.zeros(2), rate)).rows
    late = rows[rows[:, 0] > 1.0]
    assert np.mean(late[:, 9]) == pytest.approx(rate, abs=0.08)
    assert rows[-1, 6] == pytest.approx(rate * 3.0, abs=0.2)
    assert np.linalg.norm(rows[-1, 1:3] - START[:2]) < 0.1  # on the spot


def test_without_an_allocation_it_stands_idle() -> None:
    run = push(1.0, None)
    sim, modes = run.sim, run.modes
    assert set(modes) == {"idle"}
    assert np.linalg.norm(np.array(sim.robot_state("r1").base_position[:2]) - START[:2]) < 0.02


def test_it_approaches_engages_and_pushes_a_light_box() -> None:
    run = push(6.0, push_allocation(15.0))  # 15 N against 11.8 N of friction
    sim, modes = run.sim, run.modes
    assert modes[0] == "idle" and "approach" in modes and "engage" in modes and modes[-1] == "push"
    assert modes.index("approach") < modes.index("engage") < modes.index("push")
    pose = sim.object_state().pose
    assert pose[0] > 0.1  # the box moved forward
    assert abs(pose[1]) < 0.05 and abs(pose[2]) < 0.1  # pushed through its centre: straight
    assert sim.robot_state("r1").base_position[2] > 0.22  # still up


@pytest.mark.parametrize("delay_ticks", [2, 6])
def test_in_real_time_it_pushes_on_with_its_commands_acting_ticks_late(delay_ticks: int) -> None:
    # a real-time team's latency from state to command: 4 and 12 ms here
    run = push(6.0, push_allocation(15.0), delay_ticks=delay_ticks, realtime=True)
    assert run.modes[-1] == "push" and "fallen" not in run.modes
    assert run.min_height_m > 0.22
    assert run.sim.object_state().pose[0] > 0.1


def test_in_lockstep_it_pushes_with_its_commands_one_tick_late_as_pipelined() -> None:
    run = push(6.0, push_allocation(15.0), delay_ticks=1)
    assert run.modes[-1] == "push" and run.min_height_m > 0.22


def test_an_off_centre_push_turns_the_object_and_the_robot_turns_with_it() -> None:
    run = push(6.0, push_allocation(15.0, offset_m=0.2))  # pushing +x left of the centre
    sim, modes = run.sim, run.modes
    obj_yaw = sim.object_state().pose[2]
    assert obj_yaw < -0.2  # clockwise
    assert modes[-1] == "push"
    w, x, y, z = sim.robot_state("r1").base_quat
    robot_yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    assert robot_yaw == pytest.approx(obj_yaw, abs=0.15)


def test_on_mu_0_5_ground_it_learns_the_friction_and_pushes_a_fixed_box_with_at_least_40_n() -> None:
    # a 200 kg box on mu 0.5 needs 981 N: it stays put; the feet's ceiling is mu m g = 61 N, and with the
    # MPC's friction fixed at its old 0.3 the plate gave 28 N
    run = push(10.0, push_allocation(60.0), mass_kg=200.0, mu=0.5)
    last = np.array(run.press_n[-1000:])  # the filtered plate force over the last 2 s
    assert last.mean() >= 40.0
    assert "fallen" not in run.modes and run.min_height_m > 0.2
    assert set(run.modes[-1000:]) == {"push"}  # the contact held throughout
    # what it reports it can give follows what it learnt and is no more than it gave
    assert run.force_limit_n[0] < run.force_limit_n[-1] <= last.mean() + 2.0


def test_the_mpc_bench_runs_and_reports_every_figure() -> None:
    from quadteam.bench.mpc import format_mpc_bench, run_mpc_bench

    table = format_mpc_bench(run_mpc_bench(0.3))  # machinery only: timings are never asserted
    rows = ("| standing 0.3 s |", "| trot 0.6 s at 0.5 m/s turning 0.3 rad/s |", "no fall",
            "| MPC update, trot (76 updates) |", "| MPC update, standing (38 updates) |",  # every 4th tick
            "| agent tick (A1Behaviour.update", "| agent tick, CPU", "| load average")  # fmt: skip
    for row in rows:
        assert row in table
