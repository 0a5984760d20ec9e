"""coordinator.goal: the way to a goal, planned at the start and again when the object strays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coordinator.faces import face_strip
from coordinator.goal import Course, GoalRules, Replanning, plan_to_goal, planning_pose, push_direction
from coordinator.object_path import TURN_RADIUS_M, pushed_along, seed_planning
from coordinator.planner import Planner, PlannerConfig, RobotReport
from protocol.messages import PlanReason
from protocol.obstacles import Clearance, Obstacle, ObstacleShape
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
    # at the speed the rules set, 2.6 m at 0.1 m/s, slower as it starts and stops
    full_speed_s = plan.length_m / RULES.speed_mps
    assert full_speed_s + 0.25 * RULES.ramp_s < trajectory.duration_s < full_speed_s + RULES.ramp_s
    assert (plan.index, plan.reason, plan.step) == (0, PlanReason.START, 500)


def test_a_replan_starts_at_once_from_where_the_object_is(course: Course) -> None:
    # measured, with the last bits a pose reported by another process may differ in
    plan = plan_to_goal(course, (0.6 + 1e-12, 0.3 - 1e-12, 0.09999999999999999), 900, 9.0, 1,
                        PlanReason.STRAYED)  # fmt: skip
    trajectory = Trajectory.from_spec(plan.trajectory())
    assert trajectory.start_s == pytest.approx(9.0)
    np.testing.assert_allclose(trajectory.sample(9.0).q, (0.6, 0.3, 0.1), atol=1e-9)
    # planned from the pose rounded: the way found turns on every bit of its start
    assert plan.points[:3] == (0.6, 0.3, 0.1)


def test_a_pose_is_planned_from_rounded_to_a_micrometre_and_a_microradian() -> None:
    assert planning_pose((2.7755575615628914e-17, -2.7755575615628914e-17, -0.33999999999999997)) == (
        0.0, 0.0, -0.34)  # fmt: skip
    assert planning_pose((1.2345674, -0.0000004, 3.1415926536)) == (1.234567, 0.0, 3.141593)


def test_it_replans_only_after_straying_off_the_way_a_while_and_not_too_soon_after_the_last_plan() -> None:
    rules = GoalRules(stray_m=0.25, stray_for_s=1.0, min_interval_s=5.0)
    replanning = Replanning(rules, (100.0, 0.0))
    way = np.column_stack([np.linspace(0.0, 10.0, 501), np.zeros(501)])  # along y = 0
    replanning.planned(0.0, way)
    on, off = np.array([3.0, 0.0]), np.array([3.0, 0.3])
    assert not replanning.due(6.0, off)  # strayed just now
    assert not replanning.due(6.5, on)  # back: the count starts again
    assert not replanning.due(7.0, off)
    assert not replanning.due(7.9, off)
    assert replanning.due(8.0, off)
    replanning.planned(8.0)  # no way found: the last is kept
    assert not replanning.due(10.0, off) and not replanning.due(12.9, off)  # within 5 s of it
    assert replanning.due(13.0, off)
    # behind the desired position but on the way: the law's to close
    assert not any(replanning.due(t, np.array([0.5, 0.01])) for t in np.arange(14.0, 30.0, 0.01))
    # near the goal, never: the law and the face rule close what is left
    near = Replanning(rules, (3.5, 0.0))
    near.planned(0.0, way)
    assert not any(near.due(t, off) for t in np.arange(6.0, 20.0, 0.01))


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


def test_a_replan_that_finds_no_way_keeps_the_plan_and_says_why(course: Course) -> None:
    first = plan_to_goal(course, (0.0, 0.0, 0.0), 0, 0.0, 0, PlanReason.START)
    trajectory = Trajectory.from_spec(first.trajectory())
    planner = Planner(PlannerConfig(), course.outline[0], trajectory, 40.0, course)
    team = [RobotReport("r1", "-x", 0.0, True, (-0.4, 0.0), 36.0)]
    in_the_wall = np.array([1.3, 2.0, 0.0])  # no plan starts there
    for k in range(round(2.0 / 0.01)):
        planner.plan(4000 + k, 8.0 + 0.01 * k, in_the_wall, np.zeros(3), team, 0.01)
    assert planner.replans == [] and planner.trajectory is trajectory
    assert len(planner.failed_replans) == 1 and "no new one was found" in planner.failed_replans[0]


def test_a_replan_that_loops_round_is_not_taken_and_one_that_steers_back_is(course: Course) -> None:
    team = [RobotReport("r1", "-x", 0.0, True, (-0.4, 0.0), 36.0)]
    # 0.45 m beside the way through the gap; then turned back to front 3 m short of an open course's goal,
    # where a team on -x can only loop round to it
    for where, strayed, taken in ((course, (0.2, 0.45, 0.0), True), (_open_course(), (1.5, 0.2, 3.0), False)):
        first = plan_to_goal(where, (0.0, 0.0, 0.0), 0, 0.0, 0, PlanReason.START, ["-x"])
        trajectory = Trajectory.from_spec(first.trajectory())
        planner = Planner(PlannerConfig(), where.outline[0], trajectory, 60.0, where)
        for k in range(round(2.0 / 0.01)):
            planner.plan(4000 + k, 8.0 + 0.01 * k, np.array(strayed), np.zeros(3), team, 0.01)
        assert (len(planner.replans) == 1) == taken, strayed
        assert taken or "longer than" in planner.failed_replans[0]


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


def _open_course(*obstacles: Obstacle, goal=(3.0, 2.0, math.pi / 2)) -> Course:
    return Course(goal, obstacles, ((-0.4, 0.4, -0.3, 0.3),), GoalRules(room_m=0.6))


@pytest.mark.parametrize("start", [(0.0, 0.0, 0.0), (0.0, 0.0, -2.0)])
def test_a_way_for_one_face_is_a_curve_it_can_push_along_from_the_starts_yaw_to_the_goals(start) -> None:
    seed_planning(0)
    course = _open_course()
    plan = plan_to_goal(course, start, 0, 0.0, 0, PlanReason.STRAYED, ["-x"])
    path = np.array(plan.points).reshape(-1, 3)
    np.testing.assert_allclose(path[0], start, atol=1e-9)  # no jump from where the object is
    np.testing.assert_allclose(path[-1, :2], course.goal[:2], atol=1e-9)
    assert math.remainder(path[-1, 2] - course.goal[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    legs = np.diff(path[:, :2], axis=0)
    lengths = np.hypot(*legs.T)
    assert lengths.min() > 1e-6  # it moves on every leg: never turned where it stands
    heading = np.arctan2(legs[:, 1], legs[:, 0])
    off = np.abs(np.remainder(heading - (path[:-1, 2] + path[1:, 2]) / 2 + math.pi, 2 * math.pi) - math.pi)
    assert off.max() < 0.05  # the push (+x of the object, from -x) points where it goes (chords of arcs)
    # and it turns no tighter than TURN_RADIUS_M
    assert (np.abs(np.diff(path[:, 2])) / lengths).max() <= 1.01 / TURN_RADIUS_M  # chords of arcs


def test_a_team_on_one_face_passes_obstacles_nearer_its_sides_than_a_robots_depth() -> None:
    seed_planning(0)
    # a corridor 1.4 m wide: the 0.6 m box and 0.6 m of room on both sides do not fit, 0.25 m does
    walls = [Obstacle(ObstacleShape.BOX, (2.0, y), size=(1.0, 0.4)) for y in (0.9, -0.9)]
    course = _open_course(*walls, goal=(4.0, 0.0, 0.0))
    plan = plan_to_goal(course, (0.0, 0.0, 0.0), 0, 0.0, 0, PlanReason.START, ["-x"])
    trajectory = Trajectory.from_spec(plan.trajectory())
    poses = [trajectory.sample(float(t)).q for t in np.linspace(trajectory.start_s, trajectory.end_s, 2000)]
    assert max(abs(q[1]) for q in poses) < 0.2  # straight through
    # its robots behind the -x face kept clear with the footprint
    clear = Clearance((*course.outline, face_strip(course.footprint, "-x", 0.6)), walls, RULES.clearance_m)
    assert all(clear.hit(*q) is None for q in poses)
    anywhere = plan_to_goal(course, (0.0, 0.0, 0.0), 0, 0.0, 0, PlanReason.START, ["-x", "+y"])
    way = np.array(anywhere.points).reshape(-1, 3)
    assert np.abs(way[:, 1]).max() > 1.1  # robots on several faces: round a wall


def test_a_pose_is_at_the_goal_within_its_tolerance_in_position_and_in_yaw_the_short_way_round() -> None:
    goal = Course((1.0, 2.0, math.pi - 0.01), (), ((-0.4, 0.4, -0.3, 0.3),), tolerance=(0.05, 0.05))
    assert goal.reached(np.array([1.03, 2.03, -math.pi + 0.02]))  # 0.042 m; 0.03 rad across +-pi
    assert not goal.reached(np.array([1.04, 2.04, math.pi - 0.01]))  # 0.057 m
    assert not goal.reached(np.array([1.0, 2.0, math.pi - 0.07]))  # 0.06 rad
