"""What the processes that must not know the ground truth read of a scenario: the task and the roster."""

from __future__ import annotations

from pathlib import Path

import pytest

from protocol.errors import ScenarioError
from protocol.scenario import load_roster, load_scenario, load_task
from scenarios import builtin_path

BROKEN_TRUTH = """
name = "blind"
duration = 10.0
seed = 0
[object]
mass = "not read by the team"
[[terrain]]
friction = -1.0
[trajectory]
kind = "line"
points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
times = [1.0, 8.0]
yaw = "given"
""" + "".join(
    f'[[robot]]\nid = "{robot_id}"\nface = "-x"\noffset = {offset}\n'
    f"start = [-1.0, {offset}, 0.0]\njoin_at = {at}\n"
    for robot_id, offset, at in (("r1", 0.1, 0.0), ("r2", -0.1, 3.0))
)


def test_the_task_and_the_roster_never_read_the_object_or_the_terrain(tmp_path: Path) -> None:
    path = tmp_path / "blind.toml"
    path.write_text(BROKEN_TRUTH)
    with pytest.raises(ScenarioError):
        load_scenario(path)  # the whole scenario is checked, ground truth included
    assert load_task(path).duration_s == 10.0
    roster = load_roster(path)
    assert roster.name == "blind"
    assert [(r.id, r.join_at_s) for r in roster.robots] == [("r1", 0.0), ("r2", 3.0)]


@pytest.mark.parametrize("name", ["adaptive_drop", "heavy_join", "push_line"])
def test_the_roster_of_a_builtin_scenario_is_its_robots(name: str) -> None:
    assert load_roster(builtin_path(name)).robots == load_scenario(builtin_path(name)).robots


def test_a_roster_with_a_repeated_robot_id_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "twice.toml"
    path.write_text(BROKEN_TRUTH.replace('id = "r2"', 'id = "r1"'))
    with pytest.raises(ScenarioError, match="duplicate ids"):
        load_roster(path)
