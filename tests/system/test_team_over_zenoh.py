"""The wire protocol, the simulator and the agent together: real processes talking over Zenoh on loopback.

The test process stands in for the coordinator: it is a lockstep participant that publishes allocations.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from protocol.codec import encode
from protocol.command_mac import CommandKey
from protocol.geometry import face
from protocol.messages import (
    AgentStatus,
    Allocation,
    ObjectState,
    PlanTick,
    RobotAllocation,
    RobotState,
    WorldEvent,
    WorldTick,
)
from protocol.session import reliable_publisher
from protocol.working import WorkingBeacon
from quadteam.recording.recorder import read_records

from helpers.detection import record_detection
from helpers.driver import Driver, TeamRun
from helpers.routed import wait_for_log
from helpers.worlds import every_tick_put, write_scenario

pytestmark = pytest.mark.system

FOOTPRINT = (-0.4, 0.4, -0.3, 0.3)


def _push(force_n: float) -> Allocation:
    f = face(FOOTPRINT, "-x")
    return Allocation(
        step=0,
        sim_time_s=0.0,
        robots=(
            RobotAllocation(
                robot_id="r1",
                active=True,
                face="-x",
                force_n=force_n,
                direction_body=f.normal,
                contact_point_body=f.point(0.0),
                contact_offset_m=0.0,
            ),
        ),
    )


def _run(
    team: TeamRun,
    duration: float,
    allocation: Allocation | None,
    on_tick=None,
    late_join_at: float | None = None,
) -> Driver:
    path = write_scenario(team.tmp / "wire.toml", duration, late_join_at)
    team.simulator(path, "--expect", "allocator")
    team.agent("r1", "--start=-1.3,0,0")
    if late_join_at is not None:
        team.agent("r2", "--start=-1.3,1.5,0", "--join-at", str(late_join_at))
    driver = Driver(team.session_options(), allocation, on_tick)
    try:
        codes = team.wait_all()
        assert set(codes.values()) == {0}, team.logs()
        assert driver.ended.wait(5.0)
    finally:
        driver.close()
    return driver


def test_allocated_push_moves_the_object_forward(team: TeamRun) -> None:
    driver = _run(team, duration=5.0, allocation=_push(25.0))
    poses = driver.object_poses()
    assert len(poses) == 2500
    assert poses[-1][0] > 0.2  # 25 N against 11.8 N of Coulomb friction, once the pusher has arrived
    assert abs(poses[-1][1]) < 0.05 and abs(poses[-1][2]) < 0.05
    assert driver.stats("simulator")["missed_deadlines"] == 0


def test_an_allocation_for_a_robot_the_world_never_had_is_counted_and_the_team_pushes_on(
    team: TeamRun,
) -> None:
    push = _push(25.0)
    ghost = dataclasses.replace(push.robots[0], robot_id="r9", contact_offset_m=0.1)
    driver = _run(team, duration=3.0, allocation=dataclasses.replace(push, robots=(*push.robots, ghost)))
    unknown = driver.stats("r1")["unknown_robot_allocations"]
    assert 700 <= unknown <= 750  # counted (and logged) once per allocation it acted on: each decision
    assert driver.stats("r1")["rejected_messages"] == 0
    poses = driver.object_poses()
    assert len(poses) == 1500 and poses[-1][0] > 0.05  # its own share was still applied


def test_without_allocation_the_object_stays_put(team: TeamRun) -> None:
    driver = _run(team, duration=1.0, allocation=None)
    assert max(abs(p[0]) for p in driver.object_poses()) < 1e-3


def test_lockstep_run_repeated_with_the_same_seed_is_bit_identical(tmp_path: Path) -> None:
    trajectories = []
    for attempt in range(2):
        run = TeamRun(tmp_path / f"run{attempt}")
        try:
            trajectories.append(_run(run, duration=3.0, allocation=_push(25.0)).object_poses())
        finally:
            run.stop()
    assert len(trajectories[0]) == 1500
    assert trajectories[0][-1][0] > 0.01  # something happened
    assert trajectories[0] == trajectories[1]


def test_robots_starting_together_are_spawned_in_id_order_whatever_order_they_ask_in(team: TeamRun) -> None:
    path = write_scenario(team.tmp / "wire.toml", duration=0.5, late_join_at=0.0)  # r1 and r2 at 0 s
    team.simulator(path, "--expect", "allocator")
    driver = Driver(team.session_options(), None)
    try:
        second = team.agent("r2", "--start=-1.3,1.5,0")
        wait_for_log(second, "simulator found", timeout_s=60.0)
        time.sleep(3.0)  # its spawn request is in, ahead of r1's: r2 must still not be spawned first
        team.agent("r1", "--start=-1.3,0,0")
        codes = team.wait_all()
        assert set(codes.values()) == {0}, team.logs()
        assert driver.ended.wait(5.0)
    finally:
        driver.close()
    joined = [e.subject for e in driver.of_type(WorldEvent) if e.kind == "robot_joined"]
    assert joined == ["r1", "r2"]


def test_commands_from_a_session_that_did_not_spawn_the_robot_are_rejected(team: TeamRun) -> None:
    sent = []

    def hijack(driver: Driver, tick) -> None:
        if not hasattr(driver, "hijacker"):
            driver.hijacker = reliable_publisher(driver.session, driver.keys.robot_command("r1"))
        if tick.step % 50 == 10:
            zeros = (0.0,) * 3
            wrong_key = CommandKey.generate()
            forged = wrong_key.sign(
                "r1", tick.step, tick.step + 1, zeros, zeros, zeros, zeros, (40.0, 40.0, 15.0))
            driver.hijacker.put(encode(forged))
            sent.append(tick.step)

    driver = _run(team, duration=1.0, allocation=None, on_tick=hijack)
    assert driver.stats("simulator")["rejected_messages"] == len(sent) == 10


def test_malformed_messages_are_counted_and_the_run_goes_on(team: TeamRun) -> None:
    def garbage(driver: Driver, tick) -> None:
        if tick.step in (5, 6, 7):
            driver.session.put(driver.keys.robot_command("r1"), b"\x93\x01\x02")

    driver = _run(team, duration=1.0, allocation=None, on_tick=garbage)
    assert driver.stats("simulator")["rejected_messages"] == 3
    assert len(driver.object_poses()) == 500


def test_robot_scheduled_to_join_mid_run_is_spawned_at_its_time(team: TeamRun) -> None:
    driver = _run(team, duration=2.0, allocation=None, late_join_at=1.0)
    joins = {e.subject: e.sim_time_s for e in driver.of_type(WorldEvent) if e.kind == "robot_joined"}
    assert joins == {"r1": 0.0, "r2": 1.0}


def _quadteam_run(scenario: Path, out: Path, *extra: str) -> None:
    command = [sys.executable, "-m", "quadteam", "run", str(scenario), "--out", str(out), "--no-progress",
               "--robots", "pusher", *extra]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stderr


def test_quadteam_run_writes_metrics_and_a_log(tmp_path: Path) -> None:
    path = write_scenario(tmp_path / "wire.toml", duration=1.0)
    out = tmp_path / "out"
    _quadteam_run(path, out)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["scenario"] == "wire" and metrics["sim_time_s"] == 1.0
    for key in (
        "seed",
        "wall_time_s",
        "real_time_factor",
        "position_rmse_m",
        "yaw_rmse_rad",
        "final_position_error_m",
        "final_yaw_error_rad",
        "max_position_error_m",
        "contact_losses",
        "falls",
        "missed_deadlines",
        "rejected_messages",
    ):
        assert key in metrics
    assert metrics["robots"] == [{"id": "r1", "kind": "pusher", "joined_at": 0.0, "left_at": None}]
    for process in ("simulator", "coordinator", "r1"):  # what each process cost per tick (protocol.tick_cpu)
        assert 0 < metrics["process_counters"][process]["cpu_ms_per_tick"] < 1000
    assert (out / "run.mcap").stat().st_size > 10_000
    assert (out / "logs" / "simulator.log").exists()


def test_a_robot_reports_at_its_last_answer_before_each_plan_and_the_plan_waits_for_that_report(
    tmp_path: Path,
) -> None:
    path = write_scenario(tmp_path / "wire.toml", duration=1.0)
    _quadteam_run(path, tmp_path / "out")
    messages = [r.message() for r in read_records(tmp_path / "out" / "run.mcap")]
    ticks = [m for m in messages if isinstance(m, WorldTick)]
    answered = [m.step for m in messages if isinstance(m, RobotState)]
    plans = [m for m in messages if isinstance(m, PlanTick)]
    statuses = [m for m in messages if isinstance(m, AgentStatus)]
    # the pusher (every other tick) answers its first tick, then 1 + 2 k
    assert answered == [0, *range(1, 500, 2)]
    assert [t.step for t in ticks] == sorted({0, *range(1, 500, 2), *range(0, 500, 5)})
    assert every_tick_put(ticks)  # none missed
    # each plan (5 k) waits for the report of the robot's last answer before it, and the robot is asked to
    # report at exactly those answers (and its first), the last one for a plan at 500, after the run's end
    last_before = {k: max(a for a in answered if a < k) for k in range(5, 501, 5)}
    assert all(p.reported == ("r1",) and p.report_steps == (last_before[p.step],)
               for p in plans if p.step >= 5)  # fmt: skip
    assert [last_before[s] for s in (5, 10, 15)] == [3, 9, 13]
    assert [t.step for t in ticks if "r1" in t.reporting] == [0, *sorted(set(last_before.values()))]
    assert {s.step for s in statuses} >= {t.step for t in ticks if "r1" in t.reporting}
    assert {s.step for s in statuses} <= set(answered)


def test_killed_agent_is_dropped_at_once_and_its_robot_leaves(team: TeamRun) -> None:
    path = write_scenario(team.tmp / "wire.toml", duration=4.0, late_join_at=0.0)
    team.simulator(path, "--expect", "allocator", "--deadline", "30")
    team.agent("r1", "--start=-1.3,0,0")
    victim = team.agent("r2", "--start=-1.3,1.5,0")
    killed = threading.Event()

    def kill_r2(_driver: Driver, tick) -> None:
        if tick.step == 500 and not killed.is_set():
            victim.popen.kill()
            killed.set()

    driver = Driver(team.session_options(), None, kill_r2)
    try:
        assert team.wait(team.team.processes[0]) == 0, team.logs()
        assert driver.ended.wait(5.0)
    finally:
        driver.close()
    left = [e for e in driver.of_type(WorldEvent) if e.kind == "robot_left"]
    assert [e.subject for e in left] == ["r2"]
    record_detection("killed agent's robot left after the kill", left[0].sim_time_s - 1.0, "s simulated")
    assert 1.0 <= left[0].sim_time_s < 1.2  # liveliness, not the 30 s deadline
    assert driver.stats("simulator")["missed_deadlines"] == 0


def test_realtime_mode_is_paced_by_the_wall_clock(team: TeamRun) -> None:
    path = write_scenario(team.tmp / "wire.toml", duration=2.0)
    team.simulator(path, "--expect", "allocator", "--realtime")
    team.agent("r1", "--start=-1.3,0,0")
    driver = Driver(team.session_options(), None)
    try:
        assert set(team.wait_all().values()) == {0}, team.logs()
        assert driver.ended.wait(5.0)
    finally:
        driver.close()
    stats = driver.stats("simulator")
    # paced: never faster than the wall clock (how close to 1 it gets depends on the machine's load)
    assert 0.2 < stats["real_time_factor"] <= 1.01
    assert "late_commands" in stats
    assert 0.0 < stats["command_latency_median_ms"] < stats["command_latency_p99_ms"] < 1000.0


def test_realtime_run_tracks_the_path_as_lockstep_does_and_plans_at_the_coordinators_rate(
    tmp_path: Path,
) -> None:
    # 1 m along x in 4 s, then 5 s to settle: the pusher reaches the box at 2.7 s, 0.8 m behind, and the law
    # closes an error at most at 0.25 m/s more than the path's speed (coordinator/adaptive.py)
    path = write_scenario(tmp_path / "wire.toml", duration=9.0)
    metrics = {}
    for mode, extra in (("lockstep", ()), ("realtime", ("--realtime",))):
        _quadteam_run(path, tmp_path / mode, *extra)
        metrics[mode] = json.loads((tmp_path / mode / "metrics.json").read_text())
    lockstep, realtime = (metrics[m]["final_position_error_m"] for m in ("lockstep", "realtime"))
    messages = [r.message() for r in read_records(tmp_path / "realtime" / "run.mcap")]
    plans = [m.step for m in messages if isinstance(m, Allocation)]
    record_detection("real-time final error over lockstep's", realtime - lockstep, "m")
    record_detection("real-time plans of the 900 periods", len(plans), "plans")
    record_detection("real-time late commands", metrics["realtime"]["late_commands"], "of 4500 ticks")
    assert lockstep < 0.1  # the lockstep run tracks; a team that never pushed ends 1 m off
    assert abs(realtime - lockstep) < 0.05, metrics["realtime"]["process_counters"]
    # at most one plan per period of 5 ticks, and nearly every period planned (91 % on a 2-core machine
    # shared with another team's run; a coordinator that waited for reports planned 3 times in 22 s)
    assert len({step // 5 for step in plans}) == len(plans) == len(set(plans))
    assert len(plans) > 0.75 * 900, metrics["realtime"]["process_counters"]["coordinator"]


def test_pipelined_runs_with_the_coordinator_are_bit_identical(tmp_path: Path) -> None:
    path = write_scenario(tmp_path / "wire.toml", duration=3.0)
    poses = []
    for attempt in range(2):
        out = tmp_path / f"out{attempt}"
        _quadteam_run(path, out, "--lockstep", "pipelined")
        records = read_records(out / "run.mcap")
        poses.append([m.pose for m in (r.message() for r in records) if isinstance(m, ObjectState)])
    assert len(poses[0]) == 900  # the ticks the coordinator (5 k) and the pusher (1 + 2 k) answer
    assert poses[0][-1][0] > 0.01  # the coordinator made the pusher move it (it reaches the box at 2.7 s)
    assert poses[0] == poses[1]


@pytest.mark.parametrize("says_so", [True, False], ids=["saying-it-works", "silent"])
def test_a_participant_working_past_the_deadline_is_waited_for_while_it_says_so(
    team: TeamRun, says_so: bool
) -> None:
    path = write_scenario(team.tmp / "wire.toml", duration=1.0)
    team.simulator(path, "--expect", "allocator", "--deadline", "0.3")
    team.agent("r1", "--start=-1.3,0,0")
    beacons: list[WorkingBeacon] = []

    def plan_slowly(driver: Driver, tick: WorldTick) -> None:
        if tick.step != 200:
            return
        if not beacons:
            beacons.append(WorkingBeacon(reliable_publisher(driver.session, driver.keys.working("allocator")),
                                         "allocator", period_s=0.1))  # fmt: skip
        if says_so:
            with beacons[0].on(tick.step):
                time.sleep(1.0)  # a computation of more than three deadlines
        else:
            time.sleep(1.0)

    driver = Driver(team.session_options(), None, plan_slowly)
    try:
        assert team.wait(team.team.processes[0]) == 0, team.logs()
        assert driver.ended.wait(5.0)
    finally:
        for beacon in beacons:
            beacon.close()
        driver.close()
    simulator = driver.stats("simulator")
    if says_so:
        assert simulator["missed_deadlines"] == 0 and simulator["working_words"] >= 5
        assert not [e for e in driver.of_type(WorldEvent) if e.kind == "robot_dropped"]
    else:  # dropped after three misses, re-admitted by a later answer
        assert simulator["missed_deadlines"] >= 3 and simulator["working_words"] == 0
        dropped = [e.subject for e in driver.of_type(WorldEvent) if e.kind == "robot_dropped"]
        assert dropped == ["allocator"]
