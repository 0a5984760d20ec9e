"""The object's way through the course: a path of its footprint from its pose to a goal that clears every
obstacle with room for the robots that push it, planned with OMPL over SE(2), and timed for the team.

A pose of p is valid when the footprint (its parts included) lies clear of every obstacle grown by ``room_m``
(the depth of a robot at a face: the team pushes from outside the footprint;
``protocol.obstacles.Clearance``), checked along each motion every ``motion_step_m`` of the footprint's
farthest point, and the path returned again every ``SAMPLE_STEP_M``. The planner is RRT-Connect, run
``attempts`` times, and the shortest of the simplified (shortcut) paths that passes the second check is kept:
it finds a way fast but not the shortest one (round a wall rather than through a gap beside it), and RRT*,
which shortens as it goes, needs far more validity checks than these Python callbacks afford. Its samples are
uniform, so a gap less than about 0.3 m wider than the footprint and the room on both sides is a narrow
passage it rarely finds, and the way round is taken instead. The path's yaw is then shaped, where that keeps
it clear (RRT's yaws are random draws, and can turn the object the long way round): for a team that pushes
from one face, so that the face's push points along each leg, the object turned in place at the corners
(:func:`pushed_along`: a team on one face cannot push the object sideways); else turned evenly from the
start's to the goal's along the way; and the path is densified to points at most ``WAYPOINT_STEP_M`` apart, so
that the smooth trajectory through them (``protocol.trajectory``, quintic between waypoints) hugs the polyline
that was checked. :func:`timed_trajectory` gives each leg the time its length takes at ``speed_mps`` or its
turn at ``yaw_rate_rps``, whichever is longer.

Deterministic: OMPL draws from one random generator per process, seeded once (:func:`seed_planning`) before
any plan; each attempt stops on its first solution or after ``max_iterations``, never on wall time, which
would make the path depend on the machine's speed.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from protocol.errors import FieldError
from protocol.obstacles import SAMPLE_STEP_M, Clearance, Obstacle, Rect, reach_m
from protocol.scenario import TrajectorySpec

TURN_RADIUS_M = 1.0
"""the radius a team on one face turns the object at, where the way turns (``pushed_along``), m"""
ARC_STEP_RAD = 0.2
"""between two waypoints of such a turn, rad"""
WAYPOINT_STEP_M = 0.25
"""the longest leg between two waypoints of a planned path, m"""
MARGIN_M = 1.0
"""how far past the start, the goal and the obstacles the planner may take the object, m"""


class NoPath(FieldError):
    """No collision-free path was found: the goal is blocked, or the gaps are too narrow for the object and
    the robots' room."""


@dataclass(frozen=True, slots=True)
class PathRequest:
    """Where the object (``outline``: rectangles about p, body frame, m) goes, among ``obstacles``.

    ``start``, ``goal``: poses (x, y, yaw) of p, m and rad. ``room_m``: how far every obstacle is kept from
    the footprint, m (>= 0)."""

    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    outline: tuple[Rect, ...]
    obstacles: tuple[Obstacle, ...]
    room_m: float = 0.0
    motion_step_m: float = 0.05
    """how far the footprint's farthest point moves between two poses the planner checks along a motion, m;
    the path it returns is checked again at ``SAMPLE_STEP_M``"""
    push_rad: float | None = None
    """the direction the team pushes the object in, object frame (the inward normal of the one face its
    robots are on), rad; the path keeps it along the way (``pushed_along``). None: the yaw is turned evenly
    from start to goal"""
    turn_at_start: bool = True
    """with ``push_rad``: the object turned onto the first leg where it stands before it sets off (False:
    the path sets off along it at once)"""
    attempts: int = 8
    """plans made one after another (each from the generator's next draws); the shortest is kept"""
    max_iterations: int = 200_000
    """the planner's iterations in one attempt before it gives up finding a path"""

    def __post_init__(self) -> None:
        for name in ("start", "goal"):
            pose = getattr(self, name)
            if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
                raise FieldError(name, f"expected a finite pose (x, y, yaw), got {pose}")
        if not self.outline:
            raise FieldError("outline", "needs at least one rectangle")
        if not (math.isfinite(self.room_m) and self.room_m >= 0):
            raise FieldError("room_m", f"must be a finite number >= 0, got {self.room_m}")
        for name in ("attempts", "max_iterations"):
            if getattr(self, name) < 1:
                raise FieldError(name, f"must be >= 1, got {getattr(self, name)}")

    def clearance(self) -> Clearance:
        return Clearance(self.outline, self.obstacles, self.room_m)

    def reach_m(self) -> float:
        """How far the footprint reaches from p, m."""
        return reach_m(self.outline)


_seeded: list[int] = []


def seed_planning(seed: int) -> None:
    """Seed OMPL's random generator, once per process and before any plan (a later seed would not take)."""
    if _seeded:
        if _seeded[0] != seed:
            raise FieldError("seed", f"planning in this process was seeded with {_seeded[0]}, not {seed}")
        return
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_WARN)
    ou.RNG.setSeed(seed + 1)  # OMPL takes no seed 0
    _seeded.append(seed)


def plan_path(request: PathRequest) -> np.ndarray:
    """The planned path's waypoints (k, 3), start first and goal last, yaw unwrapped along it; raises
    :class:`NoPath` when the start or the goal is not clear, or no path is found."""
    clearance = request.clearance()
    for name in ("start", "goal"):
        if clearance.hit(*getattr(request, name)) is not None:
            where = getattr(request, name)
            raise NoPath(name, f"the object at {where} is within {request.room_m:g} m of an obstacle")
    step = SAMPLE_STEP_M / max(request.reach_m(), 1.0)
    for found in _solve(request, clearance):
        states = np.array(found)
        states[:, 2] = np.unwrap(states[:, 2])
        shaped = [even_yaw(states), states]
        if request.push_rad is not None:
            shaped.insert(0, pushed_along(states, request.push_rad, turn_at_start=request.turn_at_start))
        for path in shaped:
            if all(clearance.hit(*pose) is None for pose in densify(path, step)):
                return densify(path, WAYPOINT_STEP_M)
    raise NoPath(
        "goal", f"every path found comes within {request.room_m:g} m of an obstacle between its checks"
    )


def pushed_along(
    states: np.ndarray, push_rad: float, radius_m: float = TURN_RADIUS_M, turn_at_start: bool = True
) -> np.ndarray:
    """``states`` (k, 3) as a path a team pushing along ``push_rad`` (object frame) can follow: the push
    points along each leg, and each corner is rounded into an arc of up to ``radius_m`` (at most half of each
    leg it joins), along which the object turns as it goes, as a pushed object must (a team on one face
    cannot turn it in place without pushing it on). Only the goal, and the start if ``turn_at_start``, where
    the given yaws need not point along the way, are turned in place; without, the path sets off along its
    first leg at once, and the law turns the object onto it as it pushes. (m, 3)"""
    points = [states[0, :2]]
    for p in states[1:, :2]:  # legs of no length have no direction
        if float(np.hypot(*(p - points[-1]))) > 1e-9:
            points.append(p)
    if len(points) < 2:
        return states[[0, -1]]
    headings = [math.atan2(b[1] - a[1], b[0] - a[0]) for a, b in itertools.pairwise(points)]
    lengths = [float(np.hypot(*(b - a))) for a, b in itertools.pairwise(points)]
    yaw = float(states[0, 2])
    out = [np.array((*points[0], yaw))]

    def along(heading: float) -> float:
        return yaw + math.remainder(heading - push_rad - yaw, 2 * math.pi)

    yaw = along(headings[0])
    out = [*out, np.array((*points[0], yaw))] if turn_at_start else [np.array((*points[0], yaw))]
    for k in range(1, len(points) - 1):
        turn = math.remainder(headings[k] - headings[k - 1], 2 * math.pi)
        cut = min(radius_m * math.tan(abs(turn) / 2), lengths[k - 1] / 2, lengths[k] / 2)
        if abs(turn) < 1e-6 or cut < 1e-9:  # straight on, or no room to round it: turned where it stands
            out.append(np.array((*points[k], yaw)))
            yaw = along(headings[k])
            out.append(np.array((*points[k], yaw)))
            continue
        radius = cut / math.tan(abs(turn) / 2)
        entry = points[k] - cut * np.array((math.cos(headings[k - 1]), math.sin(headings[k - 1])))
        normal = np.sign(turn) * np.array((-math.sin(headings[k - 1]), math.cos(headings[k - 1])))
        centre = entry + radius * normal
        steps = max(2, math.ceil(abs(turn) / ARC_STEP_RAD))
        start_yaw = yaw
        for j in range(steps + 1):
            swept = turn * j / steps
            offset = entry - centre
            c, s_ = math.cos(swept), math.sin(swept)
            point = centre + np.array((c * offset[0] - s_ * offset[1], s_ * offset[0] + c * offset[1]))
            out.append(np.array((*point, start_yaw + swept)))
        yaw = start_yaw + turn
    out.append(np.array((*points[-1], yaw)))
    out.append(np.array((*points[-1], yaw + math.remainder(float(states[-1, 2]) - yaw, 2 * math.pi))))
    return np.array([pose for k, pose in enumerate(out) if k == 0 or not np.allclose(pose, out[k - 1])])


def even_yaw(states: np.ndarray) -> np.ndarray:
    """``states`` (k, 3) with the yaw turned from the first's to the last's (the short way) in proportion to
    the distance along the path."""
    out = states.copy()
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(states[:, :2], axis=0).T))])
    turn = math.remainder(float(states[-1, 2] - states[0, 2]), 2 * math.pi)
    out[:, 2] = states[0, 2] + turn * (along / along[-1] if along[-1] > 0 else np.linspace(0, 1, len(states)))
    return out


def _solve(request: PathRequest, clearance: Clearance) -> list[list[tuple[float, float, float]]]:
    """RRT-Connect over SE(2) between the request's poses, each attempt's path shortcut, the shortest first;
    each path's states in order."""
    from ompl import base as ob
    from ompl import geometric as og

    points = [request.start[:2], request.goal[:2], *(o.center for o in request.obstacles)]
    reach = request.reach_m()
    pad = reach + request.room_m + MARGIN_M
    extent = max((max(o.half_extents()) for o in request.obstacles), default=0.0)
    lo = np.min(points, axis=0) - pad - extent
    hi = np.max(points, axis=0) + pad + extent
    space = ob.SE2StateSpace()
    bounds = ob.RealVectorBounds(2)
    for axis in range(2):
        bounds.setLow(axis, float(lo[axis]))
        bounds.setHigh(axis, float(hi[axis]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(lambda s: clearance.hit(s.getX(), s.getY(), s.getYaw()) is None)
    info = setup.getSpaceInformation()
    # a motion is checked every SAMPLE_STEP_M of the footprint's farthest point: OMPL's resolution is a
    # fraction of the space's extent, in which a turn counts half its angle
    step = 0.5 * request.motion_step_m / max(reach, 1.0)
    info.setStateValidityCheckingResolution(step / space.getMaximumExtent())
    start, goal = space.allocState(), space.allocState()
    for state, (x, y, yaw) in ((start, request.start), (goal, request.goal)):
        state.setX(float(x))
        state.setY(float(y))
        state.setYaw(float(yaw))
    setup.setStartAndGoalStates(start, goal)
    paths: list[list[tuple[float, float, float]]] = []
    for _ in range(request.attempts):
        setup.clear()
        setup.setPlanner(og.RRTConnect(info))
        # iterations, not wall time (the planner asks once per iteration)
        calls = itertools.count(1)
        enough = ob.PlannerTerminationCondition(lambda calls=calls: next(calls) > request.max_iterations)
        found = ob.exactSolnPlannerTerminationCondition(setup.getProblemDefinition())
        setup.solve(ob.plannerOrTerminationCondition(found, enough))
        if not setup.haveExactSolutionPath():
            continue
        setup.simplifySolution()
        path = setup.getSolutionPath()
        states = [(path.getState(i).getX(), path.getState(i).getY(), path.getState(i).getYaw())
                  for i in range(path.getStateCount())]  # fmt: skip
        paths.append(states)
    setup.clear()  # nothing of OMPL's outlives the plan
    if not paths:
        raise NoPath("goal", f"no path clear of the obstacles by {request.room_m:g} m was found")
    return sorted(paths, key=lambda states: _length(states, reach))  # stable: ties keep their order


def _length(states: Sequence[tuple[float, float, float]], reach_m: float) -> float:
    """How far the footprint's farthest point travels along ``states`` at most, m: p's way plus the turns'
    arcs at the reach."""
    poses = np.array(states)
    turns = np.abs([math.remainder(float(d), 2 * math.pi) for d in np.diff(poses[:, 2])])
    return float(np.hypot(*np.diff(poses[:, :2], axis=0).T).sum() + reach_m * turns.sum())


def densify(waypoints: np.ndarray, step_m: float) -> np.ndarray:
    """``waypoints`` (k, 3) with points added on each leg, evenly, so that none is longer than ``step_m``
    (position, m) or turns more than ``step_m`` rad. (m, 3)"""
    out = [waypoints[0]]
    for a, b in itertools.pairwise(waypoints):
        n = max(1, math.ceil(max(float(np.hypot(*(b[:2] - a[:2]))), abs(float(b[2] - a[2]))) / step_m))
        out += [a + (b - a) * (k / n) for k in range(1, n + 1)]
    return np.array(out)


def timed_trajectory(
    waypoints: np.ndarray, start_s: float, speed_mps: float, yaw_rate_rps: float
) -> TrajectorySpec:
    """The waypoints (k, 3) as a trajectory of p starting at ``start_s``: each leg takes its length at
    ``speed_mps`` or its turn at ``yaw_rate_rps``, whichever is longer."""
    if not (speed_mps > 0 and yaw_rate_rps > 0):
        raise FieldError("speed_mps", f"speed and yaw rate must be > 0, got {speed_mps}, {yaw_rate_rps}")
    legs = np.diff(waypoints, axis=0)
    durations = np.maximum(np.hypot(legs[:, 0], legs[:, 1]) / speed_mps, np.abs(legs[:, 2]) / yaw_rate_rps)
    times = start_s + np.concatenate([[0.0], np.cumsum(np.maximum(durations, 1e-3))])
    return TrajectorySpec(
        kind="waypoints",
        times_s=tuple(float(t) for t in times),
        yaw="given",
        points=tuple((float(x), float(y), float(yaw)) for x, y, yaw in waypoints),
    )


def path_length_m(waypoints: Sequence[Sequence[float]]) -> float:
    """The length of the path of p, m."""
    points = np.asarray(waypoints, float)[:, :2]
    return float(np.hypot(*np.diff(points, axis=0).T).sum())
