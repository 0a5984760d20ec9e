"""quadteam.team.course (``quadteam scenarios plan``): a scenario's trajectory planned through its obstacles
to a goal, which the run then checks and follows."""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from coordinator.goal import GoalRules
from coordinator.object_path import seed_planning
from protocol.errors import FieldError
from protocol.obstacles import Clearance, Obstacle, ObstacleShape
from protocol.scenario import load_scenario, parse_scenario, scenario_toml
from protocol.trajectory import Trajectory
from quadteam.team.course import plan_course
from scenarios import builtin_path

# push_line's 0.8 x 0.6 m box with a wall across its way, a 2.3 m gap in it: the box, 0.54 m of room each
# side and 0.6 m to spare
WALLS = (Obstacle(ObstacleShape.BOX, (2.5, 2.0), size=(0.4, 1.7)),
         Obstacle(ObstacleShape.BOX, (2.5, -2.0), size=(0.4, 1.7)))  # fmt: skip
GOAL = (5.0, 1.5, 1.57)


@pytest.fixture(scope="module")
def course():
    seed_planning(0)  # push_line's seed: plan_course seeds the process's planning with it
    return replace(load_scenario(builtin_path("push_line")), obstacles=WALLS)


def test_the_planned_trajectory_ends_at_the_goal_clear_of_the_walls_and_holds_there(course) -> None:
    planned = plan_course(course, GOAL, room_m=0.54, hold_s=8.0)
    trajectory = Trajectory.from_spec(planned.scenario.trajectory)
    np.testing.assert_allclose(trajectory.sample(trajectory.end_s).q, GOAL, atol=1e-9)
    assert trajectory.start_s == GoalRules().start_delay_s
    assert planned.scenario.duration_s == pytest.approx(trajectory.end_s + 8.0)
    clear = Clearance(course.object.outline_about_p(), WALLS)
    times = np.linspace(0.0, planned.scenario.duration_s, 3000)
    assert all(clear.hit(*trajectory.sample(float(t)).q) is None for t in times)
    # through the gap: well short of the way round a wall
    assert planned.length_m < 1.3 * math.dist(course.object.initial_pose[:2], GOAL[:2])
    # the file it is written as reads back as it
    assert parse_scenario(tomllib.loads(scenario_toml(planned.scenario))) == planned.scenario


def test_a_goal_in_a_wall_is_refused_naming_the_goal(course) -> None:
    with pytest.raises(FieldError, match="goal: the object at"):
        plan_course(course, (2.5, 2.0, 0.0), room_m=0.54)


@pytest.mark.system  # quadteam.cli imports mujoco, whose first import probes GLFW in a subprocess
def test_quadteam_scenarios_plan_writes_the_file_a_run_takes(tmp_path: Path, course) -> None:
    from quadteam.cli import main

    source = tmp_path / "course.toml"
    source.write_text(scenario_toml(course))
    out = tmp_path / "planned.toml"
    plan = ["scenarios", "plan", str(source), "--goal", *(str(v) for v in GOAL), "--robot", "pusher"]
    assert main([*plan, "--out", str(out)]) == 0
    planned = load_scenario(out)
    assert planned.obstacles == WALLS and planned.trajectory.points[-1] == pytest.approx(GOAL)
    assert out.read_text().startswith("# push_line, its trajectory planned to (5.0, 1.5, 1.57):")
    assert main(["scenarios", "plan", str(source), "--goal", "2.5", "2.0", "0", "--out", str(out)]) == 2


@pytest.mark.system  # the generator's checks import mujoco (see above)
@pytest.mark.parametrize(("name", "kind"), [("through_gap", "pusher"), ("obstacle_course", "a1")])
def test_a_built_in_course_is_one_the_random_courses_keep_along_the_way_the_coordinator_plans(
    name: str, kind: str
) -> None:
    from quadteam.team.courses import COURSES
    from quadteam.team.generator import feasible
    from robot_agent.kinds import kind_figures

    scenario = load_scenario(builtin_path(name))
    assert scenario.goal is not None
    spec = kind_figures(kind)
    planned = plan_course(scenario, scenario.goal.pose, room_m=spec.length_m, hold_s=0.0)
    # the same force margin and shortfall as a random course's team: a task the team can push, with room
    assert feasible(planned.scenario, spec, COURSES.max_shortfall)
