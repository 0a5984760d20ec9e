"""A ``quadteam sweep`` or ``quadteam compare`` stopped by SIGINT stops every team, writes its report for the
runs that finished, marked as interrupted with the unfinished ones named, names the folder, exits 130 and
leaves no process behind."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers.children import process_table, reaped, wait_for_text
from helpers.worlds import write_scenario

pytestmark = pytest.mark.system


def _descendants(root: int) -> dict[int, str]:
    """The processes below ``root`` now: pid -> start time (to tell a reused pid from the same process)."""
    table = process_table()
    found, frontier = {}, [root]
    while frontier:
        parent = frontier.pop()
        for pid, (ppid, start, _) in table.items():
            if ppid == parent and pid not in found:
                found[pid] = start
                frontier.append(pid)
    return found


def _left_behind(seen: dict[int, str], marker: Path) -> list[bytes]:
    """The command lines of the ``seen`` processes still alive, and of any naming ``marker``."""
    deadline = time.monotonic() + 10.0
    while True:
        table = process_table()
        alive = [table[pid][2] for pid, start in seen.items() if pid in table and table[pid][1] == start]
        alive += [cmd for cmd in (c for _, _, c in table.values()) if str(marker).encode() in cmd]
        if not alive or time.monotonic() > deadline:
            return alive
        time.sleep(0.2)


def _interrupt(command: list[str], second_started: Path, marker: Path) -> tuple[int, str, list[bytes]]:
    """Start ``command``; once ``second_started`` exists (the first run finished: one run at a time), SIGINT
    it while the second runs. Its exit code, its stderr and what it left running."""
    proc = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)  # fmt: skip
    with reaped(proc):
        wait_for_text(second_started, "", timeout_s=300.0)
        time.sleep(2.0)  # the second run under way
        seen = _descendants(proc.pid)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=120)
    return proc.returncode, stderr, _left_behind(seen, marker)


def test_an_interrupted_sweep_reports_the_seeds_that_finished_and_names_the_folder(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    command = [sys.executable, "-m", "quadteam", "sweep", "--seed", "3", "--random", "3", "--robots",
               "pusher", "--duration", "8", "--jobs", "1", "--no-progress", "--out", str(out)]  # fmt: skip
    code, stderr, left = _interrupt(command, out / "seed-4" / "logs" / "launcher.log", out)
    assert code == 130, stderr
    assert not left, left
    line = next(line for line in stderr.splitlines() if "interrupted" in line)
    assert f"{out}/sweep.md" in line and "1 of 3 seeds finished" in line, stderr
    data = json.loads((out / "sweep.json").read_text())
    assert data["interrupted"] is True and data["unfinished_seeds"] == [4, 5]
    assert [s["seed"] for s in data["scenarios"]] == [3]
    assert data["scenarios"][0]["success"] is True  # seed 3 at 8 s: within the pusher's bar (test_sweep.py)
    assert data["success_rate"] == 1.0
    metrics = json.loads((out / "seed-3" / "metrics.json").read_text())
    assert data["scenarios"][0]["final_position_error_m"] == metrics["final_position_error_m"]
    md = (out / "sweep.md").read_text()
    assert md.splitlines()[2].startswith("**Interrupted**: 1 of 3 seeds finished")
    assert "Success rate 100 % of 1 finished" in md
    assert "| [3](seed-3/summary.md) |" in md
    unfinished_rows = [row.split(" |")[0] for row in md.splitlines() if row.endswith("| not finished |")]
    assert unfinished_rows == ["| 4", "| 5"]
    assert not (out / "seed-5").exists()  # never started


def test_an_interrupted_comparison_reports_the_variants_that_finished_and_names_the_folder(
    tmp_path: Path,
) -> None:
    scenario = write_scenario(tmp_path / "wire.toml", duration=6.0)
    out = tmp_path / "compare"
    command = [sys.executable, "-m", "quadteam", "compare", str(scenario), "--vary", "controller=adaptive,pd",
               "--robots", "pusher", "--jobs", "1", "--no-progress", "--out", str(out)]  # fmt: skip
    code, stderr, left = _interrupt(command, out / "controller-pd" / "logs" / "launcher.log", out)
    assert code == 130, stderr
    assert not left, left
    line = next(line for line in stderr.splitlines() if "interrupted" in line)
    assert f"{out}/summary.md" in line and "1 of 2 variants finished" in line, stderr
    summary = (out / "summary.md").read_text()
    assert summary.splitlines()[2].startswith("**Interrupted**: 1 of 2 variants finished")
    assert "`controller-adaptive`" in summary and "not finished: `controller-pd`" in summary
    assert list(json.loads((out / "comparison.json").read_text())) == ["controller-adaptive"]
