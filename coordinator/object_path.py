"""The object's way through the course: a path of its footprint from its pose to a goal that clears every
obstacle with room for the robots that push it, planned with OMPL over SE(2), and timed for the team.

A pose of p is valid when the outline (the footprint, its parts, and any ground the robots pushing it stand
on) lies clear of every obstacle grown by ``room_m`` (``protocol.obstacles.Clearance``; ``coordinator.goal``
says how much room a team needs), checked along each motion every ``motion_step_m`` of the outline's farthest
point, and the path returned again every ``SAMPLE_STEP_M``. The planner is RRT-Connect, run ``attempts``
times, and the shortest of the simplified (shortcut) paths that passes the second check is kept: it finds a
way fast but not the shortest one (round a wall rather than through a gap beside it), and RRT*, which
shortens as it goes, needs far more validity checks than these Python callbacks afford. Its samples are
uniform, so a gap less than about 0.3 m wider than the outline and the room on both sides is a narrow passage
it rarely finds, and the way round is taken instead.

The path's yaw is then shaped, where that keeps it clear (RRT's yaws are random draws, and can turn the object
the long way round). For a team that pushes from one face, the way becomes a curve of straight lines and arcs
along which the face's push points where the object goes, from the start's yaw to the goal's
(:func:`pushed_dubins`: such a team can neither push the object sideways nor turn it where it stands), or
failing that the polyline pushed along, its corners rounded (:func:`pushed_along`). For other teams the yaw
is turned evenly from the start's to the goal's along the way. The path is densified to points at most
``WAYPOINT_STEP_M`` apart, so that the smooth trajectory through them (``protocol.trajectory``, quintic
between waypoints) hugs the polyline that was checked. :func:`timed_trajectory` gives each leg the time its
length takes at ``speed_mps`` or its turn at ``yaw_rate_rps``, whichever is longer, and slows the legs near
either end so that the object starts and stops at a constant acceleration.

Deterministic: OMPL draws from one random generator per process, seeded once (:func:`seed_planning`) before
any plan; each attempt stops on its first solution or after ``max_iterations``, never on wall time, which
would make the path depend on the machine's speed.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from protocol.errors import FieldError
from protocol.obstacles import SAMPLE_STEP_M, Clearance, Obstacle, Rect, reach_m
from protocol.scenario import TrajectorySpec

TURN_RADIUS_M = 1.0
"""the radius a team on one face turns the object at, where the way turns (``pushed_along``), m"""
ARRIVAL_LEGS_M = (TURN_RADIUS_M, TURN_RADIUS_M / 2)
"""the lengths tried, longest first, of the straight last leg of a pushed curve, m: the object turned onto
the goal's yaw before it slows down to stop there"""
DUBINS_STEP_M = 0.5
"""between two waypoints along a leg of the planner's path that a pushed curve may be joined to, m"""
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
    """Where the object (``outline``: rectangles about p, body frame, m, its footprint first) goes, among
    ``obstacles``.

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
    turn_in_place: bool = True
    """with ``push_rad``: whether the way may turn the object where it stands (at the start, at the goal, at
    corners), which a team on one face cannot give, when no curve it can push along is clear
    (``pushed_along`` after ``pushed_dubins``); False: only such a curve, else :class:`NoPath`"""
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
    :class:`NoPath` when the start or the goal is not clear, or no path is found.

    The yaw shapes are tried in order: with ``push_rad``, every path found (shortest first) as a curve the
    team can push along (:func:`pushed_dubins`), then, if ``turn_in_place``, every one as the polyline
    pushed along with its corners rounded (:func:`pushed_along`); then, for a team that may turn the object
    in place, each path in turn, its yaw turned evenly or else as planned."""
    clearance = request.clearance()
    for name in ("start", "goal"):
        if clearance.hit(*getattr(request, name)) is not None:
            where = getattr(request, name)
            raise NoPath(name, f"the object at {where} is within {request.room_m:g} m of an obstacle")
    step = SAMPLE_STEP_M / max(request.reach_m(), 1.0)
    found = [np.array(states) for states in _solve(request, clearance)]
    for states in found:
        states[:, 2] = np.unwrap(states[:, 2])
    push_rad = request.push_rad
    # each path's yaw turned evenly, else as planned, shortest path first
    candidates: list[Callable[[], np.ndarray | None]] = [
        shaped for states in found for shaped in (lambda s=states: even_yaw(s), lambda s=states: s)
    ]
    if push_rad is not None:
        # before them, every path as a pushed curve, then (if it may turn in place) pushed along
        x0, x1, y0, y1 = request.outline[0]
        centre = ((x0 + x1) / 2, (y0 + y1) / 2)
        pushed = [lambda s=states: pushed_dubins(s, push_rad, clearance, centre) for states in found]
        turned = [lambda s=states: pushed_along(s, push_rad) for states in found]
        candidates = [*pushed, *turned, *candidates] if request.turn_in_place else pushed
    for candidate in candidates:
        path = candidate()
        if path is not None and all(clearance.hit(*pose) is None for pose in densify(path, step)):
            return densify(path, WAYPOINT_STEP_M)
    raise NoPath(
        "goal", f"every path found comes within {request.room_m:g} m of an obstacle between its checks"
    )


def pushed_along(states: np.ndarray, push_rad: float, radius_m: float = TURN_RADIUS_M) -> np.ndarray:
    """``states`` (k, 3) as a path a team pushing along ``push_rad`` (object frame) can follow: the push
    points along each leg, and each corner is rounded into an arc of up to ``radius_m`` (at most half of each
    leg it joins), along which the object turns as it goes, as a pushed object must (a team on one face
    cannot turn it in place without pushing it on). Only the start and the goal, where the given yaws need
    not point along the way, are turned in place. (m, 3)"""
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
    out.append(np.array((*points[0], yaw)))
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


def pushed_dubins(
    states: np.ndarray,
    push_rad: float,
    clearance: Clearance,
    centre_body: tuple[float, float] = (0.0, 0.0),
    radius_m: float = TURN_RADIUS_M,
) -> np.ndarray | None:
    """``states`` (k, 3) of p as a way a team pushing along ``push_rad`` (object frame) can follow, clear of
    the obstacles: the footprint's centre (``centre_body``, from p in the object frame, m) goes along Dubins
    curves (straight lines and arcs of ``radius_m``, forward only) in the direction of the push, from the
    start's pose to the goal's, both yaws kept. The curve is joined from the start through the path's
    corners, each crossed along the bisector of its legs, and points every ``DUBINS_STEP_M`` along each leg,
    along it, going each time to the farthest of them the curve reaches clear of the obstacles (checked
    every ``SAMPLE_STEP_M`` of the outline's farthest point). It ends along a straight leg of the longest
    of ``ARRIVAL_LEGS_M`` that is clear (or none).

    A pushed object turns only as it moves, at a curvature its pushers' lever across the face bounds, and
    never backs up: a polyline's corners, or a yaw that differs from the way's heading at the start or the
    goal, are turns a team on one face cannot give. It is the centre that must move along the push: the
    ground's friction acts about it, and a point off it, such as a p at a corner, swings out sideways as the
    object turns, where the friction would be a sideways push that no robot on one face can give.
    The poses of p at most about ``WAYPOINT_STEP_M`` apart along it (m, 3); None when no such curve is
    clear."""
    from ompl import base as ob

    legs = np.diff(states[:, :2], axis=0)
    keep = np.concatenate([[True], np.hypot(*legs.T) > 1e-9])
    corners = states[keep]
    if len(corners) < 2:
        return None
    # the direction of motion (a Dubins car's yaw) is the object's yaw plus the push's; the waypoints are
    # the corners, each crossed along its bisector, and points along each leg, along it
    points, cars = [corners[0, :2]], [float(corners[0, 2]) + push_rad]
    for k, (a, b) in enumerate(itertools.pairwise(corners[:, :2])):
        heading = math.atan2(b[1] - a[1], b[0] - a[0])
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / DUBINS_STEP_M))
        points += [a + (b - a) * (j / n) for j in range(1, n)]
        cars += [heading] * (n - 1)
        if k + 2 < len(corners):
            c = corners[k + 2, :2]
            bisector = (b - a) / np.hypot(*(b - a)) + (c - b) / np.hypot(*(c - b))
            cars.append(math.atan2(bisector[1], bisector[0]))  # legs never fold back: RRT's are shortcut
            points.append(b)
    points.append(corners[-1, :2])
    cars.append(float(corners[-1, 2]) + push_rad)
    r = np.asarray(centre_body, float)

    def offset(yaw: float) -> np.ndarray:
        c, s_ = math.cos(yaw), math.sin(yaw)
        return np.array((c * r[0] - s_ * r[1], s_ * r[0] + c * r[1]))

    space = ob.DubinsStateSpace(radius_m, False)

    def state_at(x: float, y: float, car: float) -> Any:
        """A Dubins state: the centre at (x, y), moving along ``car`` (rad)."""
        state = space.allocState()
        state.setX(x)
        state.setY(y)
        state.setYaw(car)
        return state

    poses = []
    for p, car in zip(points, cars, strict=True):
        centre = p + offset(car - push_rad)
        poses.append(state_at(float(centre[0]), float(centre[1]), car))
    scratch = space.allocState()
    # on an arc the outline's farthest point moves 1 + reach / radius times as far as the centre
    check_m = SAMPLE_STEP_M / (1.0 + (reach_m(clearance.outline) + float(np.hypot(*r))) / radius_m)

    rx, ry = float(r[0]), float(r[1])

    def poses_along(a: Any, b: Any, step_m: float) -> Iterator[tuple[float, float, float]]:
        """The poses of p every ``step_m`` (at most) along the curve from state ``a`` to state ``b``, in
        order (plain floats: a check stops at the first pose that hits)."""
        n = max(1, math.ceil(space.distance(a, b) / step_m))
        for k in range(n + 1):
            space.interpolate(a, b, k / n, scratch)
            yaw = scratch.getYaw() - push_rad
            c, s_ = math.cos(yaw), math.sin(yaw)
            yield scratch.getX() - (c * rx - s_ * ry), scratch.getY() - (s_ * rx + c * ry), yaw

    def along(a: Any, b: Any, step_m: float) -> list[tuple[float, float, float]]:
        return list(poses_along(a, b, step_m))

    def clear(a: Any, b: Any) -> bool:
        """Whether the curve from state ``a`` to state ``b`` clears the obstacles, checked every
        ``check_m``."""
        return all(clearance.hit(*pose) is None for pose in poses_along(a, b, check_m))

    def joined(targets: list) -> list[tuple[float, float, float]] | None:
        """The curve from the first of ``targets`` through to the last, each time to the farthest it
        reaches clear; None when it gets stuck."""
        curve = [(float(corners[0, 0]), float(corners[0, 1]), float(corners[0, 2]))]
        here = 0
        while here < len(targets) - 1:
            for there in range(len(targets) - 1, here, -1):
                if clear(targets[here], targets[there]):
                    curve += along(targets[here], targets[there], WAYPOINT_STEP_M)[1:]
                    here = there
                    break
            else:
                return None
        return curve

    goal = poses[-1]
    heading = np.array((math.cos(goal.getYaw()), math.sin(goal.getYaw())))
    for length in (*ARRIVAL_LEGS_M, 0.0):
        if length == 0.0:
            curve = joined(poses)
            break
        # the last leg straight, along the push at the goal's yaw, so the object comes to rest with it settled
        start_of_leg = np.array((goal.getX(), goal.getY())) - length * heading
        entry = state_at(float(start_of_leg[0]), float(start_of_leg[1]), goal.getYaw())
        before = [pose for pose in poses[1:-1]
                  if (np.array((pose.getX(), pose.getY())) - start_of_leg) @ heading < 0]  # fmt: skip
        if not clear(entry, goal):
            continue
        curve = joined([poses[0], *before, entry])
        if curve is not None:
            curve += along(entry, goal, WAYPOINT_STEP_M)[1:]
            break
    if curve is None:
        return None
    out = np.array(curve)
    out[:, 2] = np.unwrap(out[:, 2])
    return out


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
    start, end = space.allocState(), space.allocState()
    for state, (x, y, yaw) in ((start, request.start), (end, request.goal)):
        state.setX(float(x))
        state.setY(float(y))
        state.setYaw(float(yaw))
    setup.setStartAndGoalStates(start, end)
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
    waypoints: np.ndarray, start_s: float, speed_mps: float, yaw_rate_rps: float, ramp_s: float = 0.0
) -> TrajectorySpec:
    """The waypoints (k, 3) as a trajectory of p starting at ``start_s``: each leg takes its length at
    ``speed_mps`` or its turn at ``yaw_rate_rps``, whichever is longer, slowed near either end for a start
    from rest and a stop at constant acceleration over ``ramp_s``.

    The trajectory through the waypoints is quintic per leg, at rest at both ends and at each interior
    waypoint at the mean of its two legs' rates (``protocol.trajectory``). A first or last leg timed at full
    speed then covers its length at full speed on average while starting or ending at rest, so the path
    runs half as fast again as asked in its middle, and brakes from there to rest within the leg (2.5 s
    for 0.25 m): an object that lags a little catches up at that speed, and a team that can only push
    carries it past the goal. With the ramp, a leg whose middle lies ``sigma`` of full-speed time from the
    nearer end runs at ``min(1, sqrt(2 sigma / ramp_s))`` of full speed, the rate an acceleration of
    ``speed_mps / ramp_s`` from rest has there: full speed from ``ramp_s / 2`` of full-speed time in (0.5 m
    for 0.1 m/s and 10 s). With legs of 0.25 m a straight way then runs no faster than 4 % over
    ``speed_mps`` (7 % where a turn's legs meet straight ones), and brakes at 0.034 m/s^2 at most (0.158
    without the ramp)."""
    if not (speed_mps > 0 and yaw_rate_rps > 0):
        raise FieldError("speed_mps", f"speed and yaw rate must be > 0, got {speed_mps}, {yaw_rate_rps}")
    if not (math.isfinite(ramp_s) and ramp_s >= 0):
        raise FieldError("ramp_s", f"must be a finite number >= 0, got {ramp_s}")
    legs = np.diff(waypoints, axis=0)
    full = np.maximum(np.hypot(legs[:, 0], legs[:, 1]) / speed_mps, np.abs(legs[:, 2]) / yaw_rate_rps)
    durations = full
    if ramp_s > 0 and len(full) > 0:
        ends = np.concatenate([[0.0], np.cumsum(full)])
        middle = 0.5 * (ends[:-1] + ends[1:])
        from_end = np.minimum(middle, ends[-1] - middle)
        rate = np.minimum(1.0, np.sqrt(2.0 * from_end / ramp_s))
        durations = np.divide(full, rate, out=np.zeros_like(full), where=rate > 0)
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
