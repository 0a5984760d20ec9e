"""The way to a scenario's goal: the coordinator's plans of the object's path through the obstacles, and when
it plans again.

A scenario with a ``[goal]`` gives no trajectory: the coordinator plans one (``coordinator.object_path``) from
the object's pose when the run starts, and tracks it with the law like a given one. A team whose robots are
all on one face can push the object only along that face's normal and turn it only as it moves, so the plan
for it is a curve of straight lines and arcs along which that push points where the object goes, from the
object's yaw to the goal's (``object_path.pushed_dubins``). Its robots go where the object goes, on the strip
``room_m`` deep behind that face, and the plan keeps the footprint with that strip ``clearance_m`` from every
obstacle. A team on several faces has robots on any side, and its plan keeps the footprint ``room_m`` from
every obstacle. The first plan takes the faces the scenario's starting robots name, a replan those of the
robots reporting. The plan is timed at ``speed_mps`` and ``yaw_rate_rps``, starting and stopping over
``ramp_s``, and the first starts moving ``start_delay_s`` after it is made (the robots' first moments at
their faces).

It plans again when the object has strayed: more than ``stray_m`` off the plan's way (from its nearest
point, not from the desired position now: a lag along the way is the law's to close) for ``stray_for_s``
without a break, ``min_interval_s`` or more after the last plan, and farther than ``near_goal_m`` from the
goal. The new plan starts where the object is, at once, so the law's position error starts from nought; a
stray is what a load dropped, a slip, a team short of force or one on a single face lagging in yaw through a
turn leaves, and such a team cannot push the object back across its way: the law would drop that part of the
wrench, and the error would stay, where a new curve from the object's pose steers it in. A new plan more
than ``max_extra_m`` longer than what the old one had left is not taken: from a pose beside the way, a curve
to the goal's yaw can loop round, and the loop takes the object farther from the goal than the stray did;
the old plan is kept. A stray toward an obstacle can leave the object nearer it than the plan's room: the
new plan then keeps the largest share of it (``ROOM_SHARES``) its start allows, all the way. Between plans
the decision is pure (:class:`Replanning`); each plan is a deterministic function of the pose it starts from
(the planner's random generator is seeded once per process with the scenario's seed), so a lockstep run
plans the same paths every time. That pose is rounded to ``POSE_RESOLUTION`` first: the planner's way turns
on every bit of its start, and one pose reported by two processes differs in its last bits (the scenario's
initial yaw -0.34 comes back from the simulator as -0.33999999999999997, and the way found from it was
13.5 m long where the other was 6.9 m), so the first plan is the one a process planning the scenario's file
finds (``quadteam scenarios plan``, the random courses' time limits).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from coordinator.faces import ROBOT_DEPTH_M, face_strip
from coordinator.object_path import TURN_RADIUS_M, PathRequest, path_length_m, plan_path, timed_trajectory
from protocol.errors import FieldError, check_finite
from protocol.geometry import face
from protocol.messages import PathPlan, PlanReason
from protocol.obstacles import Clearance, Obstacle, Rect
from protocol.scenario import DEFAULT_GOAL_TOLERANCE
from protocol.schema import UNPLACED
from protocol.trajectory import Trajectory

WAY_STEP_S = 0.2
"""between two points of a plan's way that a stray is measured from (2 cm at the plans' 0.1 m/s), s"""
POSE_RESOLUTION = 1e-6
"""what a plan's start pose is rounded to (m, rad): far below what a sensor tells apart"""
ROOM_SHARES = (1.0, 0.75, 0.5, 0.25)
"""the shares of its room a plan keeps, the first that its start allows (else none)"""


@dataclass(frozen=True, slots=True)
class GoalRules:
    """How the coordinator plans to a goal and when it plans again (m, s, m/s, rad/s)."""

    room_m: float = ROBOT_DEPTH_M
    """a robot's depth at a face (``quadteam run`` gives the team's kind's length): kept between the
    footprint and every obstacle for a team on several faces, where robots may push from any side"""
    clearance_m: float = 0.25
    """kept between every obstacle and the footprint with the strip, ``room_m`` deep, its robots push from
    for a team on one face: the slack of its tracking, as far as it strays before a replan"""
    speed_mps: float = 0.1
    yaw_rate_rps: float = 0.1
    ramp_s: float = 10.0
    """how long a plan takes to reach its speed from rest, and to come to rest from it, s
    (``object_path.timed_trajectory``): the object arrives at a walk, not from a sprint past its speed"""
    start_delay_s: float = 1.0
    """from the first plan to its first motion"""
    stray_m: float = 0.1
    """how far off the plan's way (its nearest point) the object strays before it is planned again, m"""
    stray_for_s: float = 1.0
    min_interval_s: float = 5.0
    near_goal_m: float = TURN_RADIUS_M
    """within this of the goal the object is not planned again: a curve from there to the goal that turns no
    tighter than ``TURN_RADIUS_M`` must loop, and what is left is for the law and the face rule to close"""
    max_extra_m: float = TURN_RADIUS_M
    """how much longer than what the old plan had left a new plan may be, m: a stray is corrected by a
    curve little longer than the way it left, and a longer one loops round to meet the goal's yaw"""

    def __post_init__(self) -> None:
        check_finite(self, self.__dataclass_fields__)
        check_finite(self, ("speed_mps", "yaw_rate_rps"), positive=True)
        if self.ramp_s < 0:
            raise FieldError("ramp_s", f"must be >= 0, got {self.ramp_s}")


@dataclass(frozen=True, slots=True)
class Course:
    """What the plans start from: the goal pose of p (x, y, yaw; m, rad), the obstacles, and the object's
    outline as the team sees it (rectangles about p, body frame, m)."""

    goal: tuple[float, float, float]
    obstacles: tuple[Obstacle, ...]
    outline: tuple[Rect, ...]
    """the main rectangle first (the footprint), then the parts'"""
    rules: GoalRules = GoalRules()
    tolerance: tuple[float, float] = DEFAULT_GOAL_TOLERANCE
    """how near the goal the object must rest (m, rad): the task asks no more"""

    def reached(self, q: np.ndarray) -> bool:
        """Whether the pose ``q`` (3,: x, y, yaw of p) is within ``tolerance`` of the goal."""
        yaw_off = abs(math.remainder(float(q[2]) - self.goal[2], 2 * math.pi))
        return math.dist(q[:2], self.goal[:2]) <= self.tolerance[0] and yaw_off <= self.tolerance[1]

    @property
    def footprint(self) -> Rect:
        return self.outline[0]


def push_direction(footprint_about_p: tuple[float, ...], faces: Iterable[str]) -> float | None:
    """The direction (object frame, rad) a team on ``faces`` pushes in, when they are all one face (its
    inward normal); None when they are several, or none."""
    named = set(faces) - {UNPLACED}
    if len(named) != 1:
        return None
    n_x, n_y = face(footprint_about_p, named.pop()).normal.tolist()
    return math.atan2(n_y, n_x)


def planning_pose(pose: Sequence[float]) -> tuple[float, float, float]:
    """``pose`` (x, y, yaw) rounded to ``POSE_RESOLUTION``, -0.0 made 0.0: what a plan starts from."""
    digits = round(-math.log10(POSE_RESOLUTION))
    x, y, yaw = (round(float(v), digits) + 0.0 for v in pose)
    return x, y, yaw


def plan_to_goal(
    course: Course,
    pose: tuple[float, float, float],
    step: int,
    sim_time_s: float,
    index: int,
    reason: PlanReason,
    faces: Iterable[str] = (),
) -> PathPlan:
    """Plan number ``index``, from ``pose`` (x, y, yaw of p) at ``sim_time_s``, for a team on ``faces``: the
    first waits ``start_delay_s`` before it moves, a replan starts at once. A team on one face may have its
    first plan turn the object where it stands, if no curve it can push along is clear, so that the run has a
    way at all; a replan must be such a curve, else the old plan is kept (a turn in place would start the law
    with the desired yaw far from the object's). Raises
    ``coordinator.object_path.NoPath`` when there is no way."""
    r = course.rules
    pose = planning_pose(pose)
    named = set(faces) - {UNPLACED}
    push_rad = push_direction(course.footprint, named)
    if push_rad is None:
        outline, room_m = course.outline, r.room_m
    else:  # the robots go where the object goes, behind it
        strip = face_strip(course.footprint, named.pop(), r.room_m)
        outline, room_m = (*course.outline, strip), r.clearance_m
    # an object that strayed toward an obstacle is planned out with the room it has left
    rooms = (room_m * share for share in ROOM_SHARES)
    clear = (room for room in rooms if Clearance(outline, course.obstacles, room).hit(*pose) is None)
    request = PathRequest(
        pose,
        course.goal,
        outline,
        course.obstacles,
        next(clear, 0.0),
        push_rad=push_rad,
        turn_in_place=reason == PlanReason.START,
    )
    waypoints = plan_path(request)
    start_s = sim_time_s + (r.start_delay_s if reason == PlanReason.START else 0.0)
    spec = timed_trajectory(waypoints, start_s, r.speed_mps, r.yaw_rate_rps, r.ramp_s)
    return PathPlan(
        step=step,
        sim_time_s=sim_time_s,
        index=index,
        reason=reason,
        times_s=spec.times_s,
        points=tuple(v for point in spec.points for v in point),
        length_m=path_length_m(waypoints),
    )


class Replanning:
    """When the object has strayed from the plan's way long enough to plan again (module docstring), on
    its way to ``goal`` (x, y, m)."""

    def __init__(self, rules: GoalRules, goal: Sequence[float]) -> None:
        self.rules = rules
        self.goal = np.asarray(goal, float)[:2]
        self._way = np.zeros((0, 2))
        self._last_plan_s = -math.inf
        self._off_since: float | None = None

    def planned(self, sim_time_s: float, way: np.ndarray | None = None) -> None:
        """A plan was made at ``sim_time_s``, its way through the points ``way`` (k, 2: world, m, a few
        centimetres apart; None: no new way was found, the last is kept)."""
        self._last_plan_s = sim_time_s
        self._off_since = None
        if way is not None:
            self._way = np.asarray(way, float).reshape(-1, 2)

    def left_m(self, position: np.ndarray) -> float:
        """How long the plan's way is from its point nearest ``position`` (2,: world, m) to its end, m."""
        if len(self._way) == 0:
            return math.inf
        nearest = int(np.argmin(np.hypot(*(self._way - np.asarray(position, float)[:2]).T)))
        return path_length_m(self._way[nearest:])

    def keeps(self, plan: PathPlan, position: np.ndarray) -> bool:
        """Whether a new ``plan`` from ``position`` (2,) is short enough to replace the old one: at most
        ``max_extra_m`` longer than the old way from there."""
        return plan.length_m <= self.left_m(position) + self.rules.max_extra_m

    def due(self, sim_time_s: float, position: np.ndarray) -> bool:
        """Whether to plan again, the object at ``position`` (2,: world, m) at ``sim_time_s``."""
        here = np.asarray(position, float)[:2]
        off = float(np.min(np.hypot(*(self._way - here).T), initial=math.inf))
        near = float(np.hypot(*(here - self.goal))) <= self.rules.near_goal_m
        if near or not (math.isfinite(off) and off > self.rules.stray_m):
            self._off_since = None
            return False
        if self._off_since is None:
            self._off_since = sim_time_s
        return (
            sim_time_s - self._off_since >= self.rules.stray_for_s - 1e-9
            and sim_time_s - self._last_plan_s >= self.rules.min_interval_s - 1e-9
        )


def way_of(trajectory: Trajectory, step_s: float = WAY_STEP_S) -> np.ndarray:
    """The points of p's way along ``trajectory``, every ``step_s`` from its start to its end. (k, 2)"""
    times = np.append(np.arange(trajectory.start_s, trajectory.end_s, step_s), trajectory.end_s)
    return np.array([trajectory.sample(float(t)).q[:2] for t in times])
