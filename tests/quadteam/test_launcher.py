"""``quadteam run`` as a user meets it: Ctrl-C, a failing process, no orphans left behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadteam.team.launcher import PORT_FLOOR, _ephemeral_range, free_tcp_port

from helpers.worlds import write_scenario


def _processes_with(marker: str) -> list[int]:
    """PIDs of processes whose command line contains ``marker``."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if marker in cmdline and int(entry.name) != os.getpid():
                pids.append(int(entry.name))
    return pids


def _start_run(tmp_path: Path, namespace: str, duration: float) -> subprocess.Popen[str]:
    path = write_scenario(tmp_path / "launch.toml", duration=duration)
    return subprocess.Popen(
        [sys.executable, "-m", "quadteam", "run", str(path), "--out", str(tmp_path / "out"), "--no-progress",
         "--robots=pusher", "--namespace", namespace],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _wait_for_children(namespace: str, count: int, timeout_s: float = 30.0) -> list[int]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        children = _processes_with(f"--namespace={namespace}")
        if len(children) >= count:
            return children
        time.sleep(0.1)
    pytest.fail(f"the team of {namespace} did not start")


@pytest.mark.system
def test_ctrl_c_stops_the_whole_team_and_exits_130(tmp_path: Path) -> None:
    run = _start_run(tmp_path, "qt_ctrlc", duration=60.0)
    _wait_for_children("qt_ctrlc", count=2)
    time.sleep(2.0)
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=30)
    assert run.returncode == 130, err
    assert "interrupted" in err
    assert _processes_with("--namespace=qt_ctrlc") == []


@pytest.mark.system
def test_a_failing_process_fails_the_run_naming_it(tmp_path: Path) -> None:
    run = _start_run(tmp_path, "qt_fail", duration=60.0)
    children = _wait_for_children("qt_fail", count=2)
    time.sleep(2.0)
    simulator = next(p for p in children if b"\0simulator\0" in Path(f"/proc/{p}/cmdline").read_bytes())
    os.kill(simulator, signal.SIGKILL)
    _, err = run.communicate(timeout=30)
    assert run.returncode == 1
    assert "run failed: simulator exited with code -9" in err
    assert _processes_with("--namespace=qt_fail") == []


@pytest.mark.system
def test_a_broken_scenario_is_refused_before_anything_starts(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    valid = write_scenario(tmp_path / "ok.toml", duration=1.0).read_text()
    path.write_text(valid.replace("mass = 4.0", "mass = -4.0"))
    command = [sys.executable, "-m", "quadteam", "run", str(path), "--out", str(tmp_path / "o")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "object.mass: must be in (0, 1000], got -4.0" in result.stderr


def test_free_tcp_port_is_outside_the_ephemeral_range_that_listeners_on_port_0_get() -> None:
    low, _high = _ephemeral_range()
    assert all(PORT_FLOOR <= free_tcp_port() < low for _ in range(20))
