"""Every reader of a run log refuses a file that is not one, with one line and exit code 2, and still reads a
log cut off by a kill up to the cut."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from protocol.messages import WorldTick
from quadteam.cli import main
from quadteam.recording.recorder import LogError, read_records
from quadteam.recording.runlog import read_run_log

from helpers.worlds import ticks, write_log, write_scenario

TICKS = 200


def _not_mcap(path: Path) -> None:
    path.write_text("name = 'a scenario, not a log'\n")


def _empty(path: Path) -> None:
    path.write_bytes(b"")


def _no_team_channel(path: Path) -> None:
    write_log(path, [("camera/image", b"\x00" * 16), ("other/world/tock", b"\x01")])


def _missing(path: Path) -> None:
    pass


BAD_LOGS: dict[str, tuple[Callable[[Path], None], str]] = {
    "not MCAP": (_not_mcap, "not an MCAP file"),
    "empty": (_empty, "empty file, not a run log"),
    "no team channel": (_no_team_channel, "none of a run's channels"),
    "missing": (_missing, "no such file"),
}


def _run_folder(tmp_path: Path, make: Callable[[Path], None]) -> Path:
    folder = tmp_path / "run"
    folder.mkdir()
    write_scenario(folder / "scenario.toml", duration=1.0)
    make(folder / "run.mcap")
    return folder / "run.mcap"


@pytest.mark.parametrize("case", BAD_LOGS)
@pytest.mark.parametrize("command", ["report", "export"])
def test_a_log_reader_refuses_a_file_that_is_not_a_run_log_with_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str, case: str
) -> None:
    make, problem = BAD_LOGS[case]
    log = _run_folder(tmp_path, make)
    args = ["report", str(log)] if command == "report" else ["export", str(log), str(tmp_path / "out.mcap")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(log) in err and problem in err, err
    assert not (tmp_path / "run" / "metrics.json").exists() and not (tmp_path / "out.mcap").exists()


@pytest.mark.parametrize("case", BAD_LOGS)
@pytest.mark.parametrize("reader", [read_records, read_run_log])
def test_every_reader_raises_log_error_naming_the_file(
    tmp_path: Path, case: str, reader: Callable[[Path], object]
) -> None:
    make, problem = BAD_LOGS[case]
    log = tmp_path / "run.mcap"
    make(log)
    with pytest.raises(LogError, match=problem) as raised:
        reader(log)
    assert raised.value.field == str(log)


def test_a_log_cut_off_mid_record_reads_up_to_the_cut_and_still_exports(tmp_path: Path) -> None:
    log = _run_folder(tmp_path, lambda path: write_log(path, ticks(TICKS)))
    whole = log.read_bytes()
    log.write_bytes(whole[: len(whole) // 2 + 7])  # a kill: no summary, and half a record at the end
    steps = [WorldTick.from_wire(r.message().to_wire()).step for r in read_records(log)]
    assert 0 < len(steps) < TICKS and steps == list(range(len(steps)))
    assert main(["report", str(log)]) == 0
    pytest.importorskip("foxglove", reason="export draws the run's 3D scene: the 'view' extra")
    assert main(["export", str(log), str(tmp_path / "out.mcap")]) == 0


def test_a_broken_record_after_good_ones_is_refused_naming_where(tmp_path: Path) -> None:
    log = tmp_path / "run.mcap"
    write_log(log, ticks(10))
    data = log.read_bytes()
    log.write_bytes(data[:-200] + b"\xff" * 200)  # the end overwritten: a record length no file has
    with pytest.raises(LogError, match=r"broken after \d+ records"):
        list(read_records(log))
