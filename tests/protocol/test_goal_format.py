"""A scenario's ``[goal]``: instead of a trajectory, where the object must end; every error names its key."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

import scenarios
from protocol.errors import ScenarioError
from protocol.scenario import load_scenario, load_task, parse_scenario, scenario_toml
from protocol.schema import UNPLACED


def _document(**goal: object) -> dict:
    """through_gap's document with its goal's keys replaced by ``goal``'s (None: removed)."""
    document = tomllib.loads(scenarios.builtin_path("through_gap").read_text())
    for key, value in goal.items():
        if value is None:
            document["goal"].pop(key)
        else:
            document["goal"][key] = value
    return document


def test_a_goal_scenario_loads_with_no_trajectory_and_its_task_carries_the_goal_and_the_obstacles() -> None:
    path = scenarios.builtin_path("through_gap")
    scenario = load_scenario(path)
    assert scenario.trajectory is None
    assert scenario.goal is not None and scenario.goal.pose == (2.6, 0.0, 0.0)
    task = load_task(path)
    assert (task.goal, task.obstacles, task.trajectory, task.seed) == (scenario.goal, scenario.obstacles,
                                                                        None, 0)  # fmt: skip


def test_the_tolerance_has_a_default_and_the_file_written_reads_back_the_same() -> None:
    scenario = parse_scenario(_document(tolerance=None))
    assert scenario.goal is not None and scenario.goal.tolerance == (0.05, 0.05)
    assert parse_scenario(tomllib.loads(scenario_toml(scenario))) == scenario


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"pose": [1.0, 2.0]}, "goal.pose"),
        ({"tolerance": [0.05, 0.0]}, "goal.tolerance[1]"),
        ({"time_limit": 0.0}, "goal.time_limit"),
        ({"time_limit": 41.0}, "goal.time_limit"),  # after the 40 s duration
        ({"time_limit": None}, "goal.time_limit"),
        ({"speed": 0.2}, "goal.speed"),
        ({"pose": [1.3, 2.0, 0.0]}, "goal.pose"),  # the box at its goal would stand in a wall
    ],
)
def test_a_bad_goal_is_refused_naming_its_key(change: dict, field: str) -> None:
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(_document(**change))
    assert caught.value.field == field


def test_a_scenario_has_a_trajectory_or_a_goal_never_both_nor_neither() -> None:
    both = _document()
    both["trajectory"] = {"kind": "line", "points": [[0, 0, 0], [1, 0, 0]], "times": [0, 10]}
    with pytest.raises(ScenarioError, match="a scenario has a \\[trajectory\\] or a \\[goal\\], not both"):
        parse_scenario(both)
    neither = _document()
    del neither["goal"]
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(neither)
    assert caught.value.field == "trajectory"


def test_a_run_cut_short_brings_the_time_limit_down_to_its_duration() -> None:
    cut = load_scenario(scenarios.builtin_path("through_gap")).with_overrides(duration_s=5.0)
    assert cut.goal is not None and cut.goal.time_limit_s == 5.0


def test_the_task_says_which_faces_the_starting_robots_name_none_for_those_the_coordinator_places(
    tmp_path: Path,
) -> None:
    document = tomllib.loads(scenarios.builtin_path("through_gap").read_text())
    document["robot"][1] = {k: v for k, v in document["robot"][1].items() if k not in ("face", "offset")}
    document["robot"].append({**document["robot"][0], "id": "r3", "join_at": 5.0})
    path = tmp_path / "course.toml"
    path.write_text(scenario_toml(parse_scenario(document)))
    assert load_task(path).start_faces == ("-x", UNPLACED)
