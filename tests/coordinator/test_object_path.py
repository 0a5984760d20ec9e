"""coordinator.object_path: the object's way through the course (OMPL), clear of every obstacle with the
robots' room, timed for the team."""

from __future__ import annotations

import ast
import math
import subprocess
import sys

import numpy as np
import pytest

from coordinator.object_path import (
    NoPath,
    PathRequest,
    densify,
    even_yaw,
    path_length_m,
    plan_path,
    seed_planning,
    timed_trajectory,
)
from protocol.errors import FieldError
from protocol.obstacles import SAMPLE_STEP_M, Clearance, Obstacle, ObstacleShape
from protocol.trajectory import Trajectory

BOX = ((-0.4, 0.4, -0.3, 0.3),)
"""a 0.8 x 0.6 m box, p at its centre"""
WALLS = (Obstacle(ObstacleShape.BOX, (2.0, 1.65), size=(0.4, 1.5)),
         Obstacle(ObstacleShape.BOX, (2.0, -1.65), size=(0.4, 1.5)))  # fmt: skip
"""a wall across the way with a 1.8 m gap in it: the box (0.6 m wide) and 0.3 m of room each side fit with
0.6 m to spare (a narrower gap, tight round the box and the room, is rarely found: module docstring)"""
THROUGH = PathRequest((0.0, 0.0, 0.0), (4.0, 1.5, 1.57), BOX, WALLS, room_m=0.3)


@pytest.fixture(scope="module", autouse=True)
def _seeded() -> None:
    seed_planning(0)


def _planned_in_a_fresh_process() -> tuple[str, np.ndarray]:
    """THROUGH planned by a process of its own, seeded with 0 (OMPL's generator is seeded once per process,
    so a plan here would depend on the draws the tests before it made): its output and the path."""
    code = (
        "from coordinator.object_path import PathRequest, plan_path, seed_planning\n"
        "from protocol.obstacles import Obstacle, ObstacleShape\n"
        f"walls = (Obstacle('box', {WALLS[0].center}, size={WALLS[0].size}),"
        f" Obstacle('box', {WALLS[1].center}, size={WALLS[1].size}))\n"
        f"request = PathRequest({THROUGH.start}, {THROUGH.goal}, {BOX}, walls, room_m={THROUGH.room_m})\n"
        "seed_planning(0); print(plan_path(request).tolist())\n"
    )
    argv = [sys.executable, "-c", code]
    run = subprocess.run(argv, capture_output=True, text=True, timeout=120, check=True)
    return run.stdout, np.array(ast.literal_eval(run.stdout))


@pytest.mark.system  # a fresh process: OMPL is seeded once per process
def test_a_path_through_the_gap_keeps_the_room_from_every_obstacle_and_ends_at_the_goal() -> None:
    _, path = _planned_in_a_fresh_process()
    np.testing.assert_allclose(path[0], THROUGH.start)
    np.testing.assert_allclose(path[-1, :2], THROUGH.goal[:2])
    assert math.remainder(path[-1, 2] - THROUGH.goal[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    roomy = Clearance(BOX, WALLS, room_m=0.3)
    assert all(roomy.hit(*pose) is None for pose in densify(path, SAMPLE_STEP_M / 0.5))
    # through the gap, not round a wall (5.9 m), turning the quarter turn asked, not three quarters
    assert path_length_m(path) < 1.2 * math.dist(THROUGH.start[:2], THROUGH.goal[:2])
    assert path[-1, 2] - path[0, 2] == pytest.approx(1.57, abs=1e-9)
    assert np.abs(np.diff(path[:, 2])).sum() < 1.57 + 0.3


def test_the_turn_is_spread_evenly_along_the_way_the_short_way_round() -> None:
    # a bend whose own yaw (a planner's random draw) is far off; from 0 to 3.5 rad the short way is -2.78 rad
    states = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 2.5], [3.0, 1.0, 3.5]])
    short = 3.5 - 2 * math.pi
    np.testing.assert_allclose(even_yaw(states)[:, 2], [0.0, 0.75 * short, short])


def test_a_goal_without_room_or_without_a_way_is_refused_naming_it() -> None:
    with pytest.raises(NoPath, match="goal: the object at"):
        plan_path(PathRequest((0.0, 0.0, 0.0), (2.0, 1.0, 0.0), BOX, WALLS, room_m=0.3))
    # walled in: four walls round the goal
    sides = (((4.0, 1.5), (3.0, 0.2)), ((4.0, -1.5), (3.0, 0.2)),
             ((2.6, 0.0), (0.2, 3.2)), ((5.4, 0.0), (0.2, 3.2)))  # fmt: skip
    pen = tuple(Obstacle(ObstacleShape.BOX, centre, size=size) for centre, size in sides)
    with pytest.raises(NoPath, match="no path clear of the obstacles"):
        plan_path(PathRequest((0.0, 0.0, 0.0), (4.0, 0.0, 0.0), BOX, pen, room_m=0.1, attempts=1,
                              max_iterations=2_000))  # fmt: skip


def test_the_timed_path_goes_no_faster_than_asked_and_its_trajectory_keeps_clear() -> None:
    path = plan_path(THROUGH)
    spec = timed_trajectory(path, 1.0, speed_mps=0.1, yaw_rate_rps=0.1, ramp_s=10.0)
    trajectory = Trajectory.from_spec(spec)
    assert trajectory.start_s == 1.0
    assert trajectory.end_s >= 1.0 + path_length_m(path) / 0.1 - 1e-9
    exact = Clearance(BOX, WALLS)
    samples = np.linspace(trajectory.start_s, trajectory.end_s, 4000)
    assert all(exact.hit(*trajectory.sample(float(t)).q) is None for t in samples)
    speeds = [float(np.hypot(*trajectory.sample(float(t)).qd[:2])) for t in samples]
    # where a turn's legs meet straight ones the quintic still overshoots a little (up to 7 % on the ways
    # the planner finds here, which depend on what this process planned before); without the ramp, the
    # first and last legs run half as fast again as asked
    assert max(speeds) <= 0.1 * 1.2


def test_a_timed_path_starts_and_stops_over_its_ramp_not_faster_than_its_speed() -> None:
    line = np.array([(0.25 * k, 0.0, 0.0) for k in range(13)])  # 3 m in legs of 0.25 m
    ramped = Trajectory.from_spec(timed_trajectory(line, 0.0, 0.1, 0.1, ramp_s=10.0))
    sudden = Trajectory.from_spec(timed_trajectory(line, 0.0, 0.1, 0.1))
    for trajectory, fastest in ((ramped, 0.104), (sudden, 0.16)):
        samples = [trajectory.sample(float(t)) for t in np.linspace(0.0, trajectory.end_s, 3000)]
        assert max(float(d.qd[0]) for d in samples) == pytest.approx(fastest, abs=0.01)
    # how hard each brakes at the end: the sudden one from half again its speed within 2.5 s
    for trajectory, hardest in ((ramped, 0.034), (sudden, 0.158)):
        ts = np.linspace(trajectory.end_s - 5.0, trajectory.end_s, 500)
        assert min(trajectory.sample(float(t)).qdd[0] for t in ts) == pytest.approx(-hardest, abs=0.005)
    # the last leg takes twice its time at full speed, the one before it 1 / sqrt(3/4) times: 2.5 s x 1.155
    # more at each end
    assert ramped.end_s == pytest.approx(30.0 + 2 * 2.5 * 1.155, abs=0.01)
    with pytest.raises(FieldError, match="ramp_s"):
        timed_trajectory(line, 0.0, 0.1, 0.1, ramp_s=-1.0)


@pytest.mark.system  # a fresh process each: OMPL is seeded once per process
def test_a_plan_is_the_same_in_every_process_seeded_alike() -> None:
    (first, _), (second, _) = _planned_in_a_fresh_process(), _planned_in_a_fresh_process()
    assert first == second and first.startswith("[[0.0, 0.0, 0.0]")
