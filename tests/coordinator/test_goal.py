"""coordinator.goal: the way to a goal, planned at the start and again when the object strays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coordinator.goal import Course, GoalRules, Replanning, plan_to_goal, push_direction
from coordinator.object_path import pushed_along, seed_planning
from coordinator.planner import Planner, PlannerConfig, RobotReport
from protocol.messages import PlanReason
from protocol.obstacles import Clearance
from protocol.scenario import load_scenario
from protocol.schema import UNPLACED
from protocol.trajectory import Trajectory
from scenarios import builtin_path

RULES = GoalRules(room_m=0.54)


@pytest.fixture(scope="module")
def course() -> Course:
    scenario = load_scenario(builtin_path("through_gap"))
    seed_planning(scenario.seed)
    assert scenario.goal is not None
    return Course(scenario.goal.pose, scenario.obstacles, (scenario.object.footprint_about_p(),), RULES)


def test_the_first_plan_waits_then_goes_from_the_pose_to_the_goal_clear_of_the_walls(course: Course) -> None:
    plan = plan_to_goal(course, (0.0, 0.0, 0.0), 500, 1.0, 0, PlanReason.START)
    trajectory = Trajectory.from_spec(plan.trajectory())
    assert trajectory.start_s == pytest.approx(1.0 + RULES.start_delay_s)
    np.testing.assert_allclose(trajectory.sample(0.0).q, (0.0, 0.0, 0.0), atol=1e-9)
    np.testing.assert_allclose(trajectory.sample(trajectory.end_s).q, course.goal, atol=1e-9)
    clear = Clearance(course.outline, course.obstacles, RULES.room_m)
    times = np.linspace(trajectory.start_s, trajectory.end_s, 2000)
    assert all(clear.hit(*trajectory.sample(float(t)).q) is None for t in times)
    # at the speed the rules set: 2.6 m at 0.1 m/s
    assert trajectory.duration_s == pytest.approx(plan.length_m / RULES.speed_mps, rel=1e-6)
    assert (plan.index, plan.reason, plan.step) == (0, PlanReason.START, 500)


def test_a_replan_starts_at_once_from_where_the_object_is(course: Course) -> None:
    plan = plan_to_goal(course, (0.6, 0.3, 0.1), 900, 9.0, 1, PlanReason.STRAYED)
    trajectory = Trajectory.from_spec(plan.trajectory())
    assert trajectory.start_s == pytest.approx(9.0)
    np.testing.assert_allclose(trajectory.sample(9.0).q, (0.6, 0.3, 0.1), atol=1e-9)


def test_it_replans_only_after_straying_for_a_while_and_not_too_soon_after_the_last_plan() -> None:
    rules = GoalRules(stray_m=0.25, stray_for_s=1.0, min_interval_s=5.0)
    replanning = Replanning(rules)
    replanning.planned(0.0)
    on, off = np.zeros(2), np.array([0.3, 0.0])
    assert not replanning.due(6.0, off, on)  # strayed just now
    assert not replanning.due(6.5, on, on)  # back: the count starts again
    assert not replanning.due(7.0, off, on)
    assert not replanning.due(7.9, off, on)
    assert replanning.due(8.0, off, on)
    replanning.planned(8.0)
    assert not replanning.due(10.0, off, on) and not replanning.due(12.9, off, on)  # within 5 s of it
    assert replanning.due(13.0, off, on)


def test_the_planner_follows_a_new_plan_from_the_object_once_it_has_strayed(course: Course) -> None:
    first = plan_to_goal(course, (0.0, 0.0, 0.0), 0, 0.0, 0, PlanReason.START)
    footprint = course.outline[0]
    planner = Planner(PlannerConfig(), footprint, Trajectory.from_spec(first.trajectory()), 40.0, course)
    team = [RobotReport("r1", "-x", 0.0, True, (-0.4, 0.0), 36.0)]
    strayed = np.array([0.2, 0.45, 0.0])  # the path runs along y = 0
    t = 8.0
    while not planner.replans and t < 12.0:
        planner.plan(round(t * 500), t, strayed, np.zeros(3), team, 0.01)
        t += 0.01
    assert len(planner.replans) == 1 and 9.0 <= t <= 9.1  # 1 s after it strayed
    replan = planner.replans[0]
    assert (replan.index, replan.reason) == (1, PlanReason.STRAYED)
    # from where the object is, along its first leg at once (the team is on one face)
    np.testing.assert_allclose(planner.trajectory.sample(t).q[:2], strayed[:2], atol=1e-3)
    np.testing.assert_allclose(planner.trajectory.sample(planner.trajectory.end_s).q, course.goal, atol=1e-9)


def test_a_planner_with_a_given_trajectory_never_replans() -> None:
    line = Trajectory.from_spec(load_scenario(builtin_path("push_line")).trajectory)
    planner = Planner(PlannerConfig(), (-0.4, 0.4, -0.3, 0.3), line)
    for k in range(300):
        planner.plan(k, 5.0 + 0.01 * k, np.array([0.0, 2.0, 0.0]), np.zeros(3), [], 0.01)
    assert planner.replans == [] and planner.trajectory is line


def test_a_team_on_one_face_pushes_along_its_normal_and_a_team_on_several_in_no_one_direction() -> None:
    footprint = (-0.4, 0.4, -0.3, 0.3)
    assert push_direction(footprint, ["-x", "-x"]) == 0.0
    assert push_direction(footprint, ["+y"]) == pytest.approx(-math.pi / 2)
    assert push_direction(footprint, ["-x", "-y"]) is None
    assert push_direction(footprint, [UNPLACED]) is None and push_direction(footprint, []) is None


@pytest.mark.parametrize("push_rad", [0.0, math.pi / 2])
def test_the_way_for_one_face_keeps_its_push_along_each_leg_and_rounds_the_corner(push_rad: float) -> None:
    corner = np.array([[0.0, 0.0, 0.3], [2.0, 0.0, 0.0], [2.0, 2.0, 1.0]])
    path = pushed_along(corner, push_rad)
    legs = np.diff(path[:, :2], axis=0)
    moving = np.hypot(*legs.T) > 1e-9
    heading = np.arctan2(legs[:, 1], legs[:, 0])
    off = np.abs(np.remainder(heading - path[:-1, 2] - push_rad + math.pi, 2 * math.pi) - math.pi)
    assert off[moving].max() < 0.11  # a chord of a 0.2 rad arc step is 0.1 rad off its tangents
    # the object turns in place only at the start and at the goal: the corner is an arc of 1 m
    assert not moving[0] and not moving[-1] and moving[1:-1].all()
    assert min(math.dist(p, (2.0, 0.0)) for p in path[:, :2]) == pytest.approx(math.sqrt(2) - 1, abs=0.02)
    np.testing.assert_allclose(path[[0, -1]], corner[[0, -1]], atol=1e-12)


def test_a_replans_way_for_one_face_sets_off_along_its_first_leg_at_once() -> None:
    leg = np.array([[0.0, 0.0, 0.3], [2.0, 0.0, 0.0]])
    first = pushed_along(leg, 0.0)
    again = pushed_along(leg, 0.0, turn_at_start=False)
    assert first[0].tolist() == [0.0, 0.0, 0.3] and first[1].tolist() == [0.0, 0.0, 0.0]  # turned, then off
    assert again[0].tolist() == [0.0, 0.0, 0.0] and again[1][0] > 0.0  # off at once, along the leg
