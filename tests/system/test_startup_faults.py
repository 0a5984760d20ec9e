"""Start-up faults: a participant that dies before the run begins never stalls the others, a run left with
no team fails naming who never joined and why, and ``--view`` without its extra is refused at once."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from protocol.scenario import RobotSpec
from quadteam.team.launcher import ProcessSpec
from scenarios.box_world import box_world, write_world

from helpers.children import child_pid, reaped, wait_for_text
from helpers.driver import TeamRun

pytestmark = pytest.mark.system


def _pushers(path: Path, ids: list[str], duration_s: float = 2.0) -> Path:
    """A box 1.2 m wide with ``ids`` side by side behind its -x face, pushed 0.2 m in ``duration_s``."""
    offsets = [0.35 * (i - (len(ids) - 1) / 2) for i in range(len(ids))]
    placed = zip(ids, offsets, strict=True)
    robots = [RobotSpec(id=i, face="-x", offset_m=d, start=(-1.3, d, 0.0), join_at_s=0.0)
              for i, d in placed]  # fmt: skip
    world = box_world("startup", duration_s, robots, path_x_m=0.2, size_m=(0.8, 1.2, 0.4))
    return write_world(world, path)


def _run(scenario: Path, out: Path, *flags: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    command = [sys.executable, "-m", "quadteam", "run", str(scenario), "--out", str(out), "--no-progress",
               "--robots", "pusher", "--namespace", f"qt_startup_{os.getpid()}", *flags]  # fmt: skip
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _kill_agents_before_the_start(
    run: subprocess.Popen[str], out: Path, ids: list[str], at_once: bool = False
) -> float:
    """SIGKILL the agents of ``ids`` once each holds its liveliness token and has found the simulator (or, if
    ``at_once``, as soon as its process runs: before it declared anything), while the coordinator is held
    stopped so that the run cannot begin before; returns when the coordinator goes on (monotonic s)."""
    coordinator = child_pid(run.pid, "coordinator")
    os.kill(coordinator, signal.SIGSTOP)
    try:
        pids = [child_pid(run.pid, f"--id={robot_id}") for robot_id in ids]
        for robot_id in [] if at_once else ids:
            wait_for_text(out / "logs" / f"agent-{robot_id}.log", "simulator found")
        for pid in pids:
            os.kill(pid, signal.SIGKILL)
    finally:
        os.kill(coordinator, signal.SIGCONT)
    return time.monotonic()


def _finish(run: subprocess.Popen[str], timeout_s: float) -> str:
    with reaped(run):
        _, stderr = run.communicate(timeout=timeout_s)
    return stderr


@pytest.mark.parametrize("at_once", [False, True], ids=["after-its-token", "before-its-token"])
def test_an_agent_killed_before_the_start_is_not_waited_for_and_the_others_run(
    tmp_path: Path, at_once: bool
) -> None:
    out = tmp_path / "out"
    run = _run(_pushers(tmp_path / "three.toml", ["r1", "r2", "r3"]), out)
    killed_at = _kill_agents_before_the_start(run, out, ["r2"], at_once)
    stderr = _finish(run, timeout_s=90.0)
    took_s = time.monotonic() - killed_at
    assert run.returncode == 0, stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert {r["id"] for r in metrics["robots"]} == {"r1", "r3"}
    dropped = [e for e in metrics["events"] if e["kind"] == "robot_dropped" and e["subject"] == "r2"]
    assert dropped and "liveliness token vanished" in dropped[0]["detail"]  # or the launcher said it died
    assert metrics["problems"] == []
    assert took_s < 45.0  # no timeout of tens of seconds: the start and a 2 s run of two pushers


def test_a_run_none_of_whose_robots_joined_fails_naming_them_and_why(tmp_path: Path) -> None:
    out = tmp_path / "out"
    run = _run(_pushers(tmp_path / "two.toml", ["r1", "r2"]), out)
    _kill_agents_before_the_start(run, out, ["r1", "r2"])
    stderr = _finish(run, timeout_s=90.0)
    assert run.returncode == 1, stderr
    failures = [line for line in stderr.splitlines() if "run failed" in line]
    assert len(failures) == 1, stderr
    assert "run failed: no robot joined the run: r1 (its agent was killed by SIGKILL); r2 (" in failures[0]
    assert f"{out}/summary.md" in failures[0]
    summary = (out / "summary.md").read_text().splitlines()
    assert summary[2].startswith("**Failed: no robot joined the run: r1")
    assert json.loads((out / "metrics.json").read_text())["problems"][0].startswith("failed: no robot")


def test_view_without_its_extra_is_refused_before_anything_starts(tmp_path: Path) -> None:
    shadow = tmp_path / "no_view" / "foxglove"
    shadow.mkdir(parents=True)
    (shadow / "__init__.py").write_text("raise ModuleNotFoundError(\"No module named 'foxglove'\")\n")
    path = os.pathsep.join([str(shadow.parent), os.environ.get("PYTHONPATH", "")])
    env = {**os.environ, "PYTHONPATH": path}
    out = tmp_path / "out"
    run = _run(_pushers(tmp_path / "one.toml", ["r1"]), out, "--view", "0", env=env)
    stderr = _finish(run, timeout_s=30.0)
    assert run.returncode == 2, stderr
    assert len(stderr.strip().splitlines()) == 1, stderr
    assert "pip install 'quadteam[view]'" in stderr
    assert not (out / "logs").exists()  # no process was started


def test_an_expected_observer_that_dies_before_the_start_is_not_waited_for(team: TeamRun) -> None:
    scenario = _pushers(team.tmp / "one.toml", ["r1"], duration_s=1.0)
    sim = team.simulator(scenario, "--expect", "watcher")
    watcher = team.team.start(ProcessSpec("watcher", "quadteam.recording.record", (
        str(scenario), "--out", str(team.tmp / "watched"), "--id", "watcher", "--connect", team.endpoint,
        "--namespace", team.namespace)))  # fmt: skip
    # the simulator has seen the watcher's token once it waits for the robot alone; killed before it has,
    # the watcher would be one never seen, which is waited for a whole start-up grace
    wait_for_text(sim.log_path, "waiting for r1 to join")
    watcher.popen.kill()
    killed_at = time.monotonic()
    team.agent("r1", "--start=-1.3,0,0")
    wait_for_text(sim.log_path, " started ", timeout_s=15.0)  # well within the simulator's start-up grace
    assert time.monotonic() - killed_at < 10.0
    assert team.wait(sim) == 0, team.logs()
