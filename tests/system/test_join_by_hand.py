"""A robot added by hand to a running team, process by process as docs/deployment.md shows: the newcomer
answers every tick in time, engages, is allocated force, and the team tracks no worse than without it. The
same for a replica added after the start (``docker compose up --scale agent=3``): ``--id auto`` with every
robot of the scenario held."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from protocol.messages import AgentMode, AgentStatus, Allocation
from quadteam.recording.recorder import read_records
from quadteam.team.launcher import ProcessSpec

from helpers.driver import TeamRun

pytestmark = pytest.mark.system

DURATION_S = 22.0
"""push_line's whole task, its path ending at 21 s: the team is judged where the box comes to rest, not at a
moment of the path whose error depends on when (in wall time) the newcomer happened to join"""
JOIN_AFTER_START_S = 1.0
"""wall seconds after the run starts that the newcomer's process is started (about as much simulated time)"""


@dataclass(frozen=True)
class Outcome:
    metrics: dict
    joined_at_s: float | None
    contact_at_s: float | None
    """the newcomer's first report in push mode, simulated s"""
    force_at_s: float | None
    """the first allocation giving the newcomer force, simulated s"""
    newcomer_exit: int | None
    sim_log: str


BY_HAND = ("--id", "r9", "--robot", "pusher", "--start=-1.3,1.5,0")
"""a pusher the scenario does not have, naming no face: docs/deployment.md's example"""
REPLICA = ("--id", "auto", "--scenario", "push_line", "--robot", "pusher")
"""one more of compose.yaml's agent replicas: push_line's r1 and r2 are held, so it joins as r3"""


def _team_by_hand(tmp: Path, newcomer: tuple[str, ...] | None, newcomer_id: str = "r9") -> Outcome:
    """push_line's team, each process started by hand through a router; with ``newcomer``, one more agent
    (those flags) started once the run has begun, that drives robot ``newcomer_id``."""
    team = TeamRun(tmp)
    zenoh = ("--connect", team.endpoint, "--namespace", team.namespace)
    duration = ("--duration", str(DURATION_S))
    sim_log = tmp / "logs" / "simulator.log"
    late: subprocess.Popen[bytes] | None = None
    try:
        team.team.start(ProcessSpec("router", "quadteam.router", ("--listen", team.endpoint)))
        record = ("push_line", "--out", str(tmp / "results"), *duration, *zenoh)
        recorder = team.team.start(ProcessSpec("recorder", "quadteam.recording.record", record))
        sim = team.team.start(ProcessSpec("simulator", "simulator", (
            "push_line", *duration, "--expect", "recorder", "--expect", "coordinator", *zenoh)))  # fmt: skip
        team.team.start(ProcessSpec("coordinator", "coordinator", ("push_line", *zenoh)))
        for i in (1, 2):
            team.team.start(ProcessSpec(f"agent-{i}", "robot_agent", (
                "--id", "auto", "--scenario", "push_line", "--robot", "pusher", *zenoh)))  # fmt: skip
        if newcomer is not None:
            command = f"{sys.executable} -m robot_agent {' '.join((*newcomer, *zenoh))}"
            wait = f"until grep -qs ' started ' {sim_log}; do sleep 0.05; done; sleep {JOIN_AFTER_START_S}"
            with (tmp / "logs" / f"agent-{newcomer_id}.log").open("wb") as out:
                late = subprocess.Popen(["sh", "-c", f"{wait}; exec {command}"], stdout=out,
                                        stderr=subprocess.STDOUT, start_new_session=True)  # fmt: skip
        assert team.wait(sim) == 0, team.logs()
        assert team.team.wait(recorder, timeout_s=30.0) == 0, team.logs()
        if late is not None:
            late.wait(timeout=30.0)
    finally:
        team.stop()
        if late is not None and late.poll() is None:
            late.kill()
            late.wait()
    metrics = json.loads((tmp / "results" / "metrics.json").read_text())
    robots = {r["id"]: r for r in metrics["robots"]}
    contact_at = force_at = None
    for record in read_records(tmp / "results" / "run.mcap"):
        if record.key.endswith(f"/robot/{newcomer_id}/status") and contact_at is None:
            status = record.message()
            assert isinstance(status, AgentStatus)
            if status.mode == AgentMode.PUSH:
                contact_at = status.step * 0.002
        elif record.key.endswith("/team/allocation") and force_at is None:
            allocation = record.message()
            assert isinstance(allocation, Allocation)
            if any(r.robot_id == newcomer_id and r.force_n > 0.5 for r in allocation.robots):
                force_at = allocation.sim_time_s
    joined = robots.get(newcomer_id, {}).get("joined_at")
    exit_code = late.returncode if late is not None else None
    return Outcome(metrics, joined, contact_at, force_at, exit_code, sim_log.read_text())


@pytest.fixture(scope="module")
def alone(tmp_path_factory: pytest.TempPathFactory) -> Outcome:
    """push_line's team by hand with no newcomer: what a join must not make worse."""
    return _team_by_hand(tmp_path_factory.mktemp("without"), newcomer=None)


def _assert_seamless(joined: Outcome, alone: Outcome, newcomer_id: str) -> None:
    assert joined.newcomer_exit == 0, joined.sim_log[-3000:]
    assert joined.joined_at_s is not None and 0.5 < joined.joined_at_s < 6.0
    assert joined.metrics["missed_deadlines"] == 0 and joined.metrics["late_commands"] == 0
    # (two --id auto agents may race for r1: the simulator refuses one, which takes r2; not the newcomer's)
    assert not [line for line in joined.sim_log.splitlines() if "rejected" in line and newcomer_id in line]
    assert joined.contact_at_s is not None and joined.contact_at_s - joined.joined_at_s < 5.0
    assert joined.force_at_s is not None and joined.force_at_s - joined.joined_at_s < 6.0
    for error in ("final_position_error_m", "final_yaw_error_rad", "yaw_rmse_rad"):
        assert joined.metrics[error] <= alone.metrics[error] * 1.2 + 0.01, (error, joined.metrics)


def test_a_pusher_added_by_hand_engages_gets_force_and_the_team_tracks_no_worse(
    tmp_path: Path, alone: Outcome
) -> None:
    joined = _team_by_hand(tmp_path, newcomer=BY_HAND)
    _assert_seamless(joined, alone, "r9")
    # what `quadteam record` wrote can be reported on: it kept the scenario it was given (a built-in name)
    assert (tmp_path / "results" / "scenario.toml").is_file()
    report = subprocess.run([sys.executable, "-m", "quadteam", "report", str(tmp_path / "results")],
                            capture_output=True, text=True, timeout=120)  # fmt: skip
    assert report.returncode == 0, report.stderr


def test_a_replica_added_after_the_start_joins_as_an_extra_robot_and_pushes(
    tmp_path: Path, alone: Outcome
) -> None:
    joined = _team_by_hand(tmp_path, newcomer=REPLICA, newcomer_id="r3")
    _assert_seamless(joined, alone, "r3")
    assert (
        "--id auto: every robot of scenario push_line has an agent; joining as r3"
        in (tmp_path / "logs" / "agent-r3.log").read_text()
    )
