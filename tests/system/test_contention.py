"""A lockstep team beside a CPU hog that keeps every core busy ends bit-identical to the same run on a quiet
machine, and no timeout fires: the load slows the run down, never changes it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from protocol.messages import ObjectState
from quadteam.recording.recorder import read_records

from helpers.worlds import write_scenario

pytestmark = [pytest.mark.system, pytest.mark.slow]

HOG_S = 120.0
"""the hogs stop by themselves after this long (wall), whatever happens to the test"""
HOG = f"import time\nend = time.monotonic() + {HOG_S}\nwhile time.monotonic() < end:\n    pass\n"
TIMEOUT_COUNTERS = ("missing_states", "missing_allocations", "missing_reports")
"""what a participant counts when it waited an input timeout out"""


def _run(scenario: Path, out: Path) -> tuple[list[tuple[float, ...]], dict]:
    command = [sys.executable, "-m", "quadteam", "run", str(scenario), "--out", str(out), "--no-progress",
               "--robots", "pusher", "--namespace", f"qt_contention_{os.getpid()}"]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    messages = (r.message() for r in read_records(out / "run.mcap"))
    poses = [m.pose for m in messages if isinstance(m, ObjectState)]
    return poses, json.loads((out / "metrics.json").read_text())


def test_a_team_beside_a_cpu_hog_on_every_core_ends_bit_identical_to_the_quiet_run(tmp_path: Path) -> None:
    scenario = write_scenario(tmp_path / "wire.toml", duration=3.0)
    quiet, _ = _run(scenario, tmp_path / "quiet")
    hogs = [subprocess.Popen([sys.executable, "-c", HOG], start_new_session=True)
            for _ in range(os.cpu_count() or 2)]  # fmt: skip
    try:
        busy, metrics = _run(scenario, tmp_path / "busy")
        assert all(h.poll() is None for h in hogs)  # the cores were busy the whole run
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    # every tick put (the coordinator's and the pusher's), and the box moved: the pusher reaches it at 2.7 s
    assert len(quiet) == 900 and quiet[-1][0] > 0.01
    assert busy == quiet
    assert metrics["missed_deadlines"] == 0 and metrics["late_commands"] == 0
    fired = {(p, c): v for p, counters in metrics["process_counters"].items() for c, v in counters.items()
             if c in TIMEOUT_COUNTERS and v}  # fmt: skip
    assert not fired
