"""What a newcomer reads from the command line: versions, help in plain words, the scenario list."""

from __future__ import annotations

import argparse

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


def test_the_robot_kind_is_one_flag_with_the_same_choices_everywhere() -> None:
    """Commands given a scenario default to the kind it names (None); the others draw or run for the A1."""
    from quadteam.bench.soak import build_parser as soak_parser
    from quadteam.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)).choices
    random = next(a for a in sub["scenarios"]._actions if isinstance(a, argparse._SubParsersAction))
    defaults = {sub["run"]: None, sub["compare"]: None, sub["sweep"]: "a1", random.choices["random"]: "a1",
                agent_parser(): "a1", soak_parser(): "a1"}  # fmt: skip
    for parser, default in defaults.items():
        (robot,) = (a for a in parser._actions if "--robot" in a.option_strings)
        assert robot.default == default, parser.prog
        assert list(robot.choices) == ["pusher", "a1"], parser.prog


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    from quadteam.cli import PROCESS_COMMANDS, build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)).choices
    random = next(a for a in sub["scenarios"]._actions if isinstance(a, argparse._SubParsersAction))
    own = {name: parser for name, parser in sub.items() if name not in PROCESS_COMMANDS}
    return {**own, "scenarios random": random.choices["random"]}


def test_every_subcommand_describes_itself_in_its_own_help() -> None:
    for name, parser in _subcommands().items():
        assert parser.description, name


def test_every_option_with_a_default_says_it_in_its_help() -> None:
    from coordinator.__main__ import build_parser as coordinator_parser

    processes = {"agent": agent_parser(), "sim": sim_parser(), "coordinator": coordinator_parser()}
    parsers = {**_subcommands(), **processes}
    for name, parser in parsers.items():
        formatter = parser._get_formatter()
        for action in parser._actions:
            if action.option_strings and action.default not in (None, False, True, argparse.SUPPRESS):
                assert "default" in formatter._expand_help(action), f"{name} {action.option_strings[0]}"


def test_an_option_of_several_subcommands_has_the_same_choices_and_default_in_each() -> None:
    seen: dict[str, tuple[object, object, str]] = {}
    for name, parser in _subcommands().items():
        for action in parser._actions:
            flag = action.option_strings[0] if action.option_strings else None
            if flag in ("--controller", "--allocator", "--lockstep", "--log-level", "--no-progress"):
                choices = tuple(action.choices) if action.choices else None
                first = seen.setdefault(flag, (choices, action.default, name))
                assert first[:2] == (choices, action.default), f"{flag}: {name} differs from {first[2]}"
    assert {"--controller", "--allocator", "--no-progress"} <= set(seen)
    sweep = {a.option_strings[0] for a in _subcommands()["sweep"]._actions if a.option_strings}
    assert "--no-progress" in sweep and "--run-progress" not in sweep
