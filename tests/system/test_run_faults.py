"""``quadteam run`` when a process of its team dies: an agent is reported and the run goes on, the simulator
(or the coordinator) fails the run with a message naming it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers.children import child_pid, reaped, wait_for_text
from helpers.detection import record_detection
from helpers.worlds import write_scenario

pytestmark = pytest.mark.system


def _start_run(scenario: Path, out: Path) -> subprocess.Popen[str]:
    command = [sys.executable, "-m", "quadteam", "run", str(scenario), "--out", str(out), "--no-progress",
               "--robots", "pusher"]  # fmt: skip
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_an_agent_killed_mid_run_is_reported_and_the_run_completes(tmp_path: Path) -> None:
    scenario = write_scenario(tmp_path / "wire.toml", duration=4.0, late_join_at=0.0)
    out = tmp_path / "out"
    run = _start_run(scenario, out)
    with reaped(run):
        victim = child_pid(run.pid, "--id=r2")
        wait_for_text(out / "logs" / "simulator.log", " started ")
        time.sleep(1.0)
        os.kill(victim, signal.SIGKILL)
        _, stderr = run.communicate(timeout=120)
    assert run.returncode == 0, stderr
    assert "agent-r2 exited with code -9; the run goes on without it" in stderr
    metrics = json.loads((out / "metrics.json").read_text())
    robots = {r["id"]: r for r in metrics["robots"]}
    assert robots["r1"]["left_at"] is None
    assert robots["r2"]["left_at"] is not None and 0.0 < robots["r2"]["left_at"] < 4.0
    assert metrics["departed_processes"] == [{"name": "agent-r2", "exit_code": -9}]
    counters = metrics["process_counters"]
    assert {"simulator", "coordinator", "r1"} <= set(counters)  # r2 was killed: it never said goodbye
    assert counters["r1"]["rejected_messages"] == 0 and "safe_ticks" in counters["r1"]
    assert metrics["sim_time_s"] == 4.0


def test_the_simulator_killed_fails_the_run_naming_it_and_leaves_no_process(tmp_path: Path) -> None:
    scenario = write_scenario(tmp_path / "wire.toml", duration=30.0)
    out = tmp_path / "out"
    run = _start_run(scenario, out)
    children: list[int] = []
    with reaped(run):
        children = [child_pid(run.pid, arg) for arg in ("simulator", "coordinator", "--id=r1")]
        wait_for_text(out / "logs" / "simulator.log", " started ")
        os.kill(children[0], signal.SIGKILL)
        killed_at = time.monotonic()
        _, stderr = run.communicate(timeout=30)
        record_detection(
            "quadteam run exited after the simulator's kill", time.monotonic() - killed_at, "s wall"
        )
    assert run.returncode != 0
    assert "simulator exited with code -9: the run cannot go on without it" in stderr, stderr
    assert all(not Path(f"/proc/{pid}").exists() or "Z" in _state(pid) for pid in children)


def _state(pid: int) -> str:
    try:
        return (Path(f"/proc/{pid}") / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "gone"
