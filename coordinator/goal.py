"""The way to a scenario's goal: the coordinator's plans of the object's path through the obstacles, and when
it plans again.

A scenario with a ``[goal]`` gives no trajectory: the coordinator plans one (``coordinator.object_path``) from
the object's pose when the run starts, the footprint kept ``room_m`` from every obstacle, and tracks it with
the law like a given one. A team whose robots are all on one face can push the object only along that face's
normal, so the plan for it keeps that push along the way, rounding each corner into an arc
(``object_path.pushed_along``); the first plan takes the faces the scenario's starting robots name, a replan
those of the robots reporting. A replan sets off along its first leg at once, where the first plan turns the
object onto it first: a turn where the object stands, through the waypoint trajectory's spline, dips the
desired position back along the way, which the face rule reads as a use for the opposite face, while the
robots pushing are asked nothing. The plan is timed at ``speed_mps`` and ``yaw_rate_rps`` and starts moving
``start_delay_s`` after it is made (the robots' first moments at their faces).

It plans again when the object has strayed: more than ``stray_m`` off the plan's desired position for
``stray_for_s`` without a break, ``min_interval_s`` or more after the last plan. The new plan starts where the
object is, at once, so the law's position error starts from nought; a stray is what a load dropped, a slip or
a team short of force leaves, and tracking back to the old plan would drag the object along its error rather
than through the clear way from where it is. A stray toward an obstacle can leave the object nearer it than
``room_m``: the new plan then keeps the largest share of the room (``ROOM_SHARES``) its start allows, all the
way (the planner's room is one number; the robots at the faces need it where they push, which a stray sideways
does not take from them). Between plans the decision is pure (:class:`Replanning`); each plan is a
deterministic function of the pose it starts from (the planner's random generator is seeded once per process
with the scenario's seed), so a lockstep run plans the same paths every time.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from coordinator.faces import ROBOT_DEPTH_M
from coordinator.object_path import PathRequest, path_length_m, plan_path, timed_trajectory
from protocol.errors import check_finite
from protocol.geometry import face
from protocol.messages import PathPlan, PlanReason
from protocol.obstacles import Clearance, Obstacle, Rect
from protocol.schema import UNPLACED

ROOM_SHARES = (1.0, 0.75, 0.5, 0.25)
"""the shares of ``room_m`` a plan keeps, the first that its start allows (else none)"""


@dataclass(frozen=True, slots=True)
class GoalRules:
    """How the coordinator plans to a goal and when it plans again (m, s, m/s, rad/s)."""

    room_m: float = ROBOT_DEPTH_M
    """kept between the footprint and every obstacle: a robot's depth at a face (``quadteam run`` gives the
    team's kind's length)"""
    speed_mps: float = 0.1
    yaw_rate_rps: float = 0.1
    start_delay_s: float = 1.0
    """from the first plan to its first motion"""
    stray_m: float = 0.25
    stray_for_s: float = 1.0
    min_interval_s: float = 5.0

    def __post_init__(self) -> None:
        check_finite(self, self.__dataclass_fields__)
        check_finite(self, ("speed_mps", "yaw_rate_rps"), positive=True)


@dataclass(frozen=True, slots=True)
class Course:
    """What the plans start from: the goal pose of p (x, y, yaw; m, rad), the obstacles, and the object's
    outline as the team sees it (rectangles about p, body frame, m)."""

    goal: tuple[float, float, float]
    obstacles: tuple[Obstacle, ...]
    outline: tuple[Rect, ...]
    rules: GoalRules = GoalRules()


def push_direction(footprint_about_p: tuple[float, ...], faces: Iterable[str]) -> float | None:
    """The direction (object frame, rad) a team on ``faces`` pushes in, when they are all one face (its
    inward normal); None when they are several, or none."""
    named = set(faces) - {UNPLACED}
    if len(named) != 1:
        return None
    n_x, n_y = face(footprint_about_p, named.pop()).normal.tolist()
    return math.atan2(n_y, n_x)


def plan_to_goal(
    course: Course,
    pose: tuple[float, float, float],
    step: int,
    sim_time_s: float,
    index: int,
    reason: PlanReason,
    push_rad: float | None = None,
) -> PathPlan:
    """Plan number ``index``, from ``pose`` (x, y, yaw of p) at ``sim_time_s``, for a team pushing along
    ``push_rad`` (``push_direction``; None: no one direction): the first waits ``start_delay_s`` before it
    moves, a replan starts at once. Raises ``coordinator.object_path.NoPath`` when there is no way."""
    r = course.rules
    # an object that strayed toward an obstacle is planned out with the room it has left
    rooms = (r.room_m * share for share in ROOM_SHARES)
    clear = (room for room in rooms if Clearance(course.outline, course.obstacles, room).hit(*pose) is None)
    room_m = next(clear, 0.0)
    request = PathRequest(
        tuple(pose),
        course.goal,
        course.outline,
        course.obstacles,
        room_m,
        push_rad=push_rad,
        turn_at_start=reason == PlanReason.START,
    )
    waypoints = plan_path(request)
    start_s = sim_time_s + (r.start_delay_s if reason == PlanReason.START else 0.0)
    spec = timed_trajectory(waypoints, start_s, r.speed_mps, r.yaw_rate_rps)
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
    """When the object has strayed from the plan long enough to plan again (module docstring)."""

    def __init__(self, rules: GoalRules) -> None:
        self.rules = rules
        self._last_plan_s = -math.inf
        self._off_since: float | None = None

    def planned(self, sim_time_s: float) -> None:
        """A plan was made at ``sim_time_s``."""
        self._last_plan_s = sim_time_s
        self._off_since = None

    def due(self, sim_time_s: float, position: np.ndarray, desired: np.ndarray) -> bool:
        """Whether to plan again, the object at ``position`` (2,) and the plan's desired position
        ``desired`` (2,) at ``sim_time_s`` (m, world frame)."""
        off = float(np.hypot(*(np.asarray(position, float)[:2] - np.asarray(desired, float)[:2])))
        if not (math.isfinite(off) and off > self.rules.stray_m):
            self._off_since = None
            return False
        if self._off_since is None:
            self._off_since = sim_time_s
        return (
            sim_time_s - self._off_since >= self.rules.stray_for_s - 1e-9
            and sim_time_s - self._last_plan_s >= self.rules.min_interval_s - 1e-9
        )
