"""``quadteam sweep``: a short sweep of real pusher teams writes its files, and the success rate adds up."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from quadteam.cli import main
from quadteam.report.sweep import SweepEntry, SweepResult, write_sweep

# seed 3 (a 4.5 kg box on an arc, four pushers) ended 0.024 m off the path after 8 s when this was written
CI_SEEDS, CI_DURATION_S, MIN_SUCCESS_RATE = ("--seed", "3", "--random", "1"), "8", 1.0


def _entry(seed: int, success: bool, final: float | None) -> SweepEntry:
    return SweepEntry(seed, 5.0, 0.5, 2, final, final, math.nan, None, 0, 0, success)


@pytest.mark.system
def test_short_pusher_sweep_writes_its_files_and_succeeds(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    argv = ["sweep", *CI_SEEDS, "--robots", "pusher", "--duration", CI_DURATION_S, "--out", str(out)]
    assert main(argv) == 0
    data = json.loads((out / "sweep.json").read_text())
    assert {"success_rate", "scenarios"} <= set(data)
    keys = {"seed", "final_position_error_m", "position_rmse_m", "mass_estimate_error",
            "friction_estimate_error", "contact_losses", "falls", "success"}  # fmt: skip
    assert all(keys <= set(s) for s in data["scenarios"])
    assert data["success_rate"] == sum(s["success"] for s in data["scenarios"]) / len(data["scenarios"])
    assert (out / "sweep.md").is_file() and (out / "seed-3" / "run.mcap").is_file()
    assert data["success_rate"] >= MIN_SUCCESS_RATE, data["scenarios"]


def test_success_rate_is_the_fraction_of_successes_and_json_is_strict(tmp_path: Path) -> None:
    result = SweepResult("pusher", "adaptive", (_entry(1, True, 0.05), _entry(2, False, None)), tmp_path)
    write_sweep(result)
    text = (tmp_path / "sweep.json").read_text()
    data = json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in strict JSON"))
    assert data["success_rate"] == 0.5
    assert data["scenarios"][0]["mass_estimate_error"] is None
    assert data["median_final_position_error_m"] == 0.05
    assert "Success rate 50 %" in (tmp_path / "sweep.md").read_text()


def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, caplog: pytest.LogCaptureFixture, capsys) -> None:
    # the parser's one-line refusal (tests/quadteam/test_cli_numbers.py)
    with pytest.raises(SystemExit) as bad_count:
        main(["sweep", "--random", "0", "--out", str(tmp_path)])
    assert bad_count.value.code == 2 and "--random" in capsys.readouterr().err
    with pytest.raises(SystemExit) as bad_kind:
        main(["sweep", "--random", "2", "--robots", "tank", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert bad_kind.value.code == 2 and "invalid choice: 'tank'" in err and "\n" not in err
