"""What a newcomer reads from the command line: versions, help in plain words, the scenario list."""

from __future__ import annotations

import pytest

from quadteam.cli import main
from robot_agent.__main__ import build_parser as agent_parser
from simulator.__main__ import build_parser as sim_parser


def test_version_prints_the_installed_version(capsys) -> None:
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.startswith("quadteam 0.")


@pytest.mark.parametrize("parser", [agent_parser, sim_parser])
def test_help_is_plain_words_naming_the_quadteam_command(parser) -> None:
    text = parser().format_help()
    assert "``" not in text and ":func:" not in text and "python -m" not in text
    assert "quadteam " in text


def test_scenarios_lists_each_with_its_robot_kind_and_what_it_is_for(capsys) -> None:
    assert main(["scenarios"]) == 0
    rows = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()}
    assert "3 x a1" in rows["adaptive_drop"] and "The paper's first comparison" in rows["adaptive_drop"]
    assert "3 x pusher" in rows["three_pushers"] and "Three robots push a box 1 m;" in rows["three_pushers"]
    assert "Default demo" in rows["push_line"]
