"""A ``quadteam run`` stopped by a signal, even one started in the background with SIGINT ignored, stops its
team, reports what was recorded marked as interrupted, and names the folder."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers.children import reaped, wait_for_text
from helpers.worlds import write_scenario

pytestmark = pytest.mark.system


def test_a_background_run_stopped_by_sigint_reports_what_it_recorded_and_names_the_folder(
    tmp_path: Path,
) -> None:
    scenario = write_scenario(tmp_path / "wire.toml", duration=30.0)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "quadteam", "run", str(scenario), "--out", str(out), "--no-progress",
               "--robots", "pusher", "--namespace", f"qt_interrupted_{os.getpid()}"]  # fmt: skip
    # as `quadteam run ... &` in a script: the shell starts it with SIGINT ignored
    run = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))  # fmt: skip
    with reaped(run):
        wait_for_text(out / "logs" / "simulator.log", " started ")
        time.sleep(1.0)  # some of the run recorded
        run.send_signal(signal.SIGINT)
        _, stderr = run.communicate(timeout=60)
    assert run.returncode == 130, stderr
    assert f"{out}/summary.md" in stderr and "interrupted at" in stderr
    summary = (out / "summary.md").read_text().splitlines()
    assert summary[2].startswith("**Interrupted at ")
    metrics = json.loads((out / "metrics.json").read_text())
    assert 0.0 < metrics["sim_time_s"] < 30.0
    assert metrics["problems"][0].startswith("interrupted at")
