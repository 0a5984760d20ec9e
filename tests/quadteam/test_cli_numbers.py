"""Every option that takes numbers refuses a bad value with one line naming the option, and exit 2."""

from __future__ import annotations

from collections.abc import Callable

import pytest

import coordinator.__main__ as coordinator_main
import robot_agent.__main__ as agent_main
import simulator.__main__ as simulator_main
from quadteam.cli import main as quadteam_main
from quadteam.recording import record

BAD = [
    (quadteam_main, ["sweep", "--random", "2", "--duration", "nan"], "argument --duration: expected a"),
    (quadteam_main, ["run", "push_line", "--duration", "-3"], "argument --duration: must be > 0, got '-3'"),
    (quadteam_main, ["run", "push_line", "--seed", "1.5"], "argument --seed: expected an integer, got '1.5'"),
    (quadteam_main, ["run", "push_line", "--deadline", "0"], "argument --deadline: must be > 0"),
    (quadteam_main, ["sweep", "--random", "0"], "argument --random: must be >= 1, got '0'"),
    (quadteam_main, ["compare", "push_line", "--vary", "seed=1,2", "--duration", "x"], "argument --duration"),
    (quadteam_main, ["scenarios", "random", "--seed", "-1"], "argument --seed: must be >= 0"),
    (
        agent_main.main,
        ["--id", "r1", "--start=a,b,c"],
        "--start: item 1 of 'a,b,c': expected a number",
    ),
    (agent_main.main, ["--id", "r1", "--start", "-1.3,0"], "argument --start: expected x,y,yaw (3 numbers)"),
    (agent_main.main, ["--id", "r1", "--join-at", "-1"], "argument --join-at: must be >= 0"),
    (simulator_main.main, ["push_line", "--max-misses", "two"], "argument --max-misses: expected an integer"),
    (coordinator_main.main, ["push_line", "--rate", "inf"], "argument --rate: expected a finite number"),
    (record.main, ["push_line", "--out", "x", "--duration", "0"], "argument --duration: must be > 0"),
]


@pytest.mark.parametrize(("entry", "argv", "message"), BAD, ids=[" ".join(b[1]) for b in BAD])
def test_a_bad_number_gives_one_line_naming_the_option_and_exit_2(
    capsys: pytest.CaptureFixture[str], entry: Callable[[list[str]], int], argv: list[str], message: str
) -> None:
    with pytest.raises(SystemExit) as exited:
        entry(argv)
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


@pytest.mark.parametrize("argv", [["--start", "-1.3,0,0"], ["--start=-1.3,0,0"], ["--start", "-1.3,-2,-0.5"]])
def test_a_start_with_a_negative_x_is_a_value_not_an_option(argv: list[str]) -> None:
    args = agent_main.build_parser().parse_args(["--id", "r1", *argv])
    assert args.start[0] == -1.3 and len(args.start) == 3
