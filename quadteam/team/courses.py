"""Random obstacle courses a team can do, drawn from one documented distribution (``quadteam scenarios random
--obstacles N``).

A course is a random scenario (:mod:`quadteam.team.generator`: its object, ground and loads) with a goal in
place of a trajectory and ``N`` obstacles (1-5) between the object and the goal. The distribution
(:class:`CourseDistribution` holds its ranges; every draw is uniform unless said otherwise):

- object: as the scenarios', its initial pose (0, 0, yaw0), yaw0 in [-pi/2, pi/2].
- goal: 3-6 m from p's start, within 0.6 rad of the object's +x (the way the robots behind -x push it), its
  yaw up to 1 rad off yaw0 either way; tolerance 0.05 m and 0.05 rad.
- obstacles: a box (70 %; each side 0.3-1.5 m, turned by up to pi/2 either way) or a cylinder (radius
  0.2-0.6 m), centred between 25 % and 75 % of the way from the start to the goal and up to 1.5 m to either
  side of it.
- ground and loads: as the scenarios', along the planned way.
- robots: 2-4 of the kind behind the -x face, spread over its usable length: the fewest that pass the
  scenarios' force checks along the planned way.
- time: the limit is 1 s (the plan's start) plus 1.5 times the planned way's time, rounded up to a second;
  the run lasts 5 s more.

A draw is kept only if the course is one (the footprint, moved straight from its start to the goal with its
yaw turned evenly, meets an obstacle), the robots' starts are clear of every obstacle, a way exists (the
coordinator's planner finds one from the object's start for a team on -x, with room for the kind's robots:
``coordinator.goal.plan_to_goal``) at most twice as long as the straight line, and the team passes the
scenarios' checks along it (:func:`quadteam.team.generator.feasible`) but may leave out up to 20 % of the
wrench, not 5 % (the sideways friction on an object turning as it is pushed, which no robot on one face can
give); otherwise everything is drawn again from the same generator.
The planner draws from OMPL's one random generator per process, which is seeded with the course's seed
before the first draw (``coordinator.object_path.seed_planning``): a process draws one course, and the same
seed, kind and count always give the same bytes. The coordinator plans again when the run starts, in its
own process, where nothing has drawn before: a draw kept after others were rejected is planned again by a
process of its own (``quadteam scenarios plan``), as the coordinator will plan it, and its time limit, its
detour and the team's checks come from that plan (this process's, drawn after the rejected ones', can be
another way: 82 s where the coordinator's took 112 s).
"""

from __future__ import annotations

import math
import subprocess
import sys
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from coordinator.goal import Course, GoalRules, plan_to_goal
from coordinator.object_path import NoPath, path_length_m, seed_planning
from protocol.errors import FieldError
from protocol.messages import PlanReason
from protocol.obstacles import Clearance, Obstacle, ObstacleShape, first_hit
from protocol.robot_kind import Kind
from protocol.scenario import (
    GoalSpec,
    ObjectSpec,
    RobotSpec,
    Scenario,
    ScenarioError,
    TrajectorySpec,
    load_scenario,
    scenario_toml,
)
from protocol.trajectory import Trajectory
from quadteam.team.feasibility import GRAVITY_MPS2
from quadteam.team.generator import (
    DISTRIBUTION,
    FORCE_MARGIN,
    MAX_ROBOTS,
    MIN_ROBOTS,
    Distribution,
    Generated,
    Range,
    draw_loads,
    draw_object,
    draw_terrain,
    face_offsets,
    feasible,
    robot_behind,
    rounded,
)
from robot_agent.behaviour import KindFigures
from robot_agent.kinds import kind_figures

MAX_OBSTACLES = 5
MAX_ATTEMPTS = 200
PUSH_FACE = "-x"
"""the face the course's robots push from"""


@dataclass(frozen=True, slots=True)
class CourseDistribution:
    """The ranges of the random courses (see the module's docstring for how each is used)."""

    goal_distance_m: Range = Range(3.0, 6.0)
    goal_bearing_rad: float = 0.6
    goal_turn_rad: float = 1.0
    box_probability: float = 0.7
    box_side_m: Range = Range(0.3, 1.5)
    cylinder_radius_m: Range = Range(0.2, 0.6)
    along: Range = Range(0.25, 0.75)
    """where an obstacle's centre is along the way from the start to the goal, as a fraction of it"""
    across_m: float = 1.5
    """how far to either side of that way it is at most, m"""
    max_detour: float = 2.0
    """the longest planned way kept, over the straight line from the start to the goal"""
    max_shortfall: float = 0.2
    """the part of the wrench the way needs that the team may leave out at its worst: on a curve, a point p
    off the object's centre moves along the push while the rest of the object slides partly sideways, and
    the friction's sideways part is one no robot on one face can give (the object yaws a little, and the
    coordinator plans again if it strays)"""
    time_margin: float = 1.5
    """the time limit's share of the planned way's time"""
    after_limit_s: float = 5.0
    """the run's length past the time limit, s"""

    def __post_init__(self) -> None:
        if not 0.0 <= self.box_probability <= 1.0:
            raise FieldError("box_probability", f"must be in [0, 1], got {self.box_probability}")
        for name in ("goal_bearing_rad", "goal_turn_rad", "across_m", "max_detour", "max_shortfall",
                     "time_margin", "after_limit_s"):  # fmt: skip
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise FieldError(name, f"must be a finite number >= 0, got {getattr(self, name)}")


COURSES = CourseDistribution()


def random_course(
    seed: int,
    kind: str = "pusher",
    obstacles: int = 3,
    distribution: CourseDistribution = COURSES,
    scenarios: Distribution = DISTRIBUTION,
) -> Generated:
    """The course of ``seed`` (int >= 0) with ``obstacles`` (1-5) for robots of ``kind``; FieldError for bad
    arguments. Seeds this process's planning with ``seed`` (one course per process: module docstring)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise FieldError("seed", f"must be an integer >= 0, got {seed!r}")
    if isinstance(obstacles, bool) or not isinstance(obstacles, int) or not 1 <= obstacles <= MAX_OBSTACLES:
        raise FieldError("--obstacles", f"must be an integer from 1 to {MAX_OBSTACLES}, got {obstacles!r}")
    spec = kind_figures(kind)
    seed_planning(seed)
    rng = np.random.default_rng(seed)
    for attempt in range(1, MAX_ATTEMPTS + 1):
        scenario = _draw(rng, seed, kind, obstacles, spec, distribution, scenarios)
        if scenario is not None and attempt > 1:
            scenario = _as_the_coordinator_plans(scenario, spec, distribution)
        if scenario is not None:
            return Generated(scenario, scenario_toml(scenario, _header(seed, kind, obstacles)), attempt)
    raise RuntimeError(f"no feasible course in {MAX_ATTEMPTS} draws for seed {seed}, robots {kind}")


def _draw(
    rng: np.random.Generator,
    seed: int,
    kind: str,
    count: int,
    spec: KindFigures,
    dist: CourseDistribution,
    base: Distribution,
) -> Scenario | None:
    """One draw of everything; None when it is not a feasible course."""
    obj = draw_object(rng, base)
    start = obj.initial_pose
    bearing = start[2] + rng.uniform(-dist.goal_bearing_rad, dist.goal_bearing_rad)
    distance = dist.goal_distance_m.draw(rng)
    goal = (
        rounded(start[0] + distance * math.cos(bearing)),
        rounded(start[1] + distance * math.sin(bearing)),
        rounded(start[2] + rng.uniform(-dist.goal_turn_rad, dist.goal_turn_rad)),
    )
    obstacles = tuple(_draw_obstacle(rng, start, goal, dist) for _ in range(count))
    rules = GoalRules(room_m=spec.length_m)
    course = Course(goal, obstacles, obj.outline_about_p(), rules)
    if not _in_the_way(obj, start, goal, obstacles):
        return None
    try:
        plan = plan_to_goal(course, start, 0, 0.0, 0, PlanReason.START, [PUSH_FACE])
    except NoPath:
        return None
    if plan.length_m > dist.max_detour * math.dist(start[:2], goal[:2]):
        return None
    trajectory = plan.trajectory()
    path = Trajectory.from_spec(trajectory)
    terrain = draw_terrain(rng, path, base)
    events = draw_loads(rng, obj, path, base)
    mass = obj.mass_kg + sum(e.mass_kg for e in events)
    if MAX_ROBOTS * spec.push_limit_n < FORCE_MARGIN * max(p.friction for p in terrain) * mass * GRAVITY_MPS2:
        return None  # no team is strong enough: do not search for one
    time_limit = _time_limit(path, rules, dist)
    duration = time_limit + dist.after_limit_s
    name = f"random_course_{kind}_{seed}"
    for size in range(MIN_ROBOTS, MAX_ROBOTS + 1):
        offsets = face_offsets(obj, PUSH_FACE, size, spec)
        if offsets is None:
            return None  # no more fit on the face
        team = tuple(
            robot_behind(obj, path, spec, f"r{i + 1}", PUSH_FACE, offset, 0.0)
            for i, offset in enumerate(offsets)
        )
        if not _starts_clear(team, spec, obstacles):
            continue
        try:
            twin = Scenario(
                name, duration, seed, obj, terrain, trajectory, team, events, Kind(kind), obstacles
            )
            if not feasible(twin, spec, dist.max_shortfall):
                continue
            return Scenario(
                name, duration, seed, obj, terrain, None, team, events, Kind(kind), obstacles,
                GoalSpec(goal, time_limit),
            )  # fmt: skip
        except ScenarioError:
            continue
    return None


def _time_limit(path: Trajectory, rules: GoalRules, dist: CourseDistribution) -> float:
    """The plan's start plus ``time_margin`` times the planned way's time, rounded up to a second (s)."""
    return float(math.ceil(rules.start_delay_s + dist.time_margin * path.duration_s))


def _as_the_coordinator_plans(
    course: Scenario, spec: KindFigures, dist: CourseDistribution
) -> Scenario | None:
    """``course`` with its time limit from the way the coordinator will plan (:func:`coordinators_way`);
    None when that way is missing, longer than ``max_detour`` allows, or one the team cannot push."""
    assert course.goal is not None
    way = coordinators_way(course)
    if way is None:
        return None
    straight_m = math.dist(course.object.initial_pose[:2], course.goal.pose[:2])
    if path_length_m(way.points) > dist.max_detour * straight_m:
        return None
    twin = replace(course, trajectory=way, goal=None)
    if not feasible(twin, spec, dist.max_shortfall):
        return None
    time_limit = _time_limit(Trajectory.from_spec(way), GoalRules(room_m=spec.length_m), dist)
    return replace(course, goal=replace(course.goal, time_limit_s=time_limit),
                   duration_s=time_limit + dist.after_limit_s)  # fmt: skip


def coordinators_way(course: Scenario) -> TrajectorySpec | None:
    """The trajectory the coordinator plans for the goal ``course`` when its run starts, planned by a process
    of its own that has drawn nothing before (``quadteam scenarios plan``); None when it finds no way."""
    with tempfile.TemporaryDirectory(prefix="quadteam-course-") as folder:
        source, planned = Path(folder) / "course.toml", Path(folder) / "planned.toml"
        source.write_text(scenario_toml(course, f"# {course.name}, to be planned"))
        argv = [sys.executable, "-m", "quadteam", "scenarios", "plan", str(source), "--hold", "0",
                "--out", str(planned)]  # fmt: skip
        done = subprocess.run(argv, capture_output=True, text=True, check=False)
        return load_scenario(planned).trajectory if done.returncode == 0 else None


def _draw_obstacle(
    rng: np.random.Generator,
    start: tuple[float, float, float],
    goal: tuple[float, float, float],
    dist: CourseDistribution,
) -> Obstacle:
    way = np.asarray(goal[:2]) - np.asarray(start[:2])
    across = np.array((-way[1], way[0])) / float(np.hypot(*way))
    centre = np.asarray(start[:2]) + dist.along.draw(rng) * way + rng.uniform(-1, 1) * dist.across_m * across
    where = (rounded(centre[0], 2), rounded(centre[1], 2))
    if rng.uniform() < dist.box_probability:
        size = (rounded(dist.box_side_m.draw(rng), 2), rounded(dist.box_side_m.draw(rng), 2))
        return Obstacle(
            ObstacleShape.BOX, where, size=size, yaw_rad=rounded(rng.uniform(-1, 1) * math.pi / 2)
        )
    return Obstacle(ObstacleShape.CYLINDER, where, radius_m=rounded(dist.cylinder_radius_m.draw(rng), 2))


def _in_the_way(
    obj: ObjectSpec,
    start: tuple[float, float, float],
    goal: tuple[float, float, float],
    obstacles: tuple[Obstacle, ...],
) -> bool:
    """Whether the footprint, moved straight from ``start`` to ``goal`` with its yaw turned evenly, meets an
    obstacle."""
    turn = math.remainder(goal[2] - start[2], 2 * math.pi)
    shares = np.linspace(0.0, 1.0, 200)
    origin, way = np.asarray(start[:2]), np.asarray(goal[:2]) - np.asarray(start[:2])
    poses = [(*(origin + s * way), start[2] + s * turn) for s in shares]
    return first_hit(shares, poses, obj.outline_about_p(), obstacles) is not None


def _starts_clear(team: tuple[RobotSpec, ...], spec: KindFigures, obstacles: tuple[Obstacle, ...]) -> bool:
    """Whether every robot's start (its ``length x width`` rectangle) clears every obstacle."""
    half_l, half_w = spec.length_m / 2, spec.width_m / 2
    clearance = Clearance([(-half_l, half_l, -half_w, half_w)], obstacles)
    return all(clearance.hit(*robot.start) is None for robot in team)


def _header(seed: int, kind: str, obstacles: int) -> str:
    return "\n".join(
        [
            f"# Generated by `quadteam scenarios random --seed {seed} --robots {kind} "
            f"--obstacles {obstacles}`",
            "# (quadteam/team/courses.py). Drawn from its documented distribution: the random scenarios'",
            "# object, ground and loads; a goal 3-6 m ahead; boxes and cylinders in the way; 2-4 robots",
            "# behind -x. Kept only when the coordinator's planner finds a way and the team can push it.",
        ]
    )
