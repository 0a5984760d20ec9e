"""Scenario files: TOML -> validated, frozen dataclasses, and back (:func:`scenario_toml`).

A scenario describes one run: the object (ground truth that only the simulator reads), the terrain, the
desired trajectory of the object's reference point p, the robots and timed events.

Every problem raises :class:`~protocol.errors.ScenarioError` whose ``field`` is the TOML path of the bad
value (``object.mass``, ``terrain[2].region``, ``robot[1].start[0]``). The dataclasses validate themselves,
so building one in code with a bad value fails the same way; a dataclass names the TOML key of its own
table (``mass``, not ``mass_kg``) and the parser puts the path of the table in front (``object.mass``).

Frames and units: lengths in m, masses in kg, times in s of simulated time, angles in rad. "Body frame" is
the object's frame centred on the geometric centre of its main box; the footprint is that box's
rectangle ``[-size[0]/2, size[0]/2] x [-size[1]/2, size[1]/2]``.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, fields, replace
from itertools import pairwise
from pathlib import Path
from typing import Any

from protocol.errors import ScenarioError
from protocol.obstacles import Clearance, Obstacle, Rect
from protocol.robot_kind import Kind
from protocol.schema import FACES, ROBOT_ID_PATTERN, UNPLACED

SHAPES = ("box", "composite")
TRAJECTORY_KINDS = ("waypoints", "line", "arc", "figure8")
YAW_MODES = ("given", "tangent")
EVENT_KINDS = ("drop_load",)
ROBOT_KINDS = tuple(kind.value for kind in Kind)
MAX_DURATION_S = 3600.0
DEFAULT_LOAD_SIZE = (0.2, 0.2, 0.2)

_ROBOT_ID = re.compile(ROBOT_ID_PATTERN)
_POINT = (-1e-3, 1e-3, -1e-3, 1e-3)
"""a robot's start as an outline: the point it spawns at"""
# Relative slack for the inertia triangle inequality: a flat plate has Izz = Ixx + Iyy exactly, which
# rounding must not turn into a rejection.
_TRIANGLE_SLACK = 1e-12


# ---------------------------------------------------------------------------------------------------------
# Value checks: each returns the normalised value (float, tuple of floats, ...) or raises ScenarioError.


def _type_name(value: object) -> str:
    return type(value).__name__


def _real(field: str, value: object) -> float:
    """``value`` as a finite float. Bools are rejected although Python counts them as ints."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(field, f"expected a number, got {_type_name(value)}")
    if not math.isfinite(value):
        raise ScenarioError(field, f"must be finite, got {value}")
    return float(value)


def _bounded(
    field: str, value: object, low: float, high: float, *, closed_low: bool = False, closed_high: bool = True
) -> float:
    """A finite float in the interval from ``low`` to ``high`` (open or closed at each end)."""
    x = _real(field, value)
    below = x < low if closed_low else x <= low
    above = x > high if closed_high else x >= high
    if below or above:
        interval = f"{'[' if closed_low else '('}{low:g}, {high:g}{']' if closed_high else ')'}"
        raise ScenarioError(field, f"must be in {interval}, got {x}")
    return x


def _positive(field: str, value: object) -> float:
    x = _real(field, value)
    if x <= 0.0:
        raise ScenarioError(field, f"must be > 0, got {x}")
    return x


def _non_negative(field: str, value: object) -> float:
    x = _real(field, value)
    if x < 0.0:
        raise ScenarioError(field, f"must be >= 0, got {x}")
    return x


def _integer(field: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(field, f"expected an integer, got {_type_name(value)}")
    if value < low:
        raise ScenarioError(field, f"must be >= {low}, got {value}")
    return value


def _string(field: str, value: object) -> str:
    if not isinstance(value, str):
        raise ScenarioError(field, f"expected a string, got {_type_name(value)}")
    if not value:
        raise ScenarioError(field, "must not be empty")
    return value


def _choice(field: str, value: object, choices: tuple[str, ...]) -> str:
    text = _string(field, value)
    if text not in choices:
        raise ScenarioError(field, f"must be one of {', '.join(map(repr, choices))}, got {text!r}")
    return text


def _sequence(field: str, value: object, what: str) -> Sequence[Any]:
    if not isinstance(value, list | tuple):
        raise ScenarioError(field, f"expected {what}, got {_type_name(value)}")
    return value


def _numbers(field: str, value: object) -> tuple[float, ...]:
    """A list of any length of finite numbers."""
    items = _sequence(field, value, "a list of numbers")
    return tuple(_real(f"{field}[{i}]", x) for i, x in enumerate(items))


def _vector(field: str, value: object, length: int) -> tuple[float, ...]:
    """Exactly ``length`` finite numbers."""
    items = _sequence(field, value, f"{length} numbers")
    if len(items) != length:
        raise ScenarioError(field, f"expected {length} numbers, got {len(items)}")
    return _numbers(field, items)


def _box_size(field: str, value: object) -> tuple[float, ...]:
    """Full extents (x, y, z) of a box, m, each in (0, 10]."""
    size = _vector(field, value, 3)
    return tuple(_bounded(f"{field}[{i}]", s, 0, 10) for i, s in enumerate(size))


def _items(field: str, value: object, kind: type) -> tuple[Any, ...]:
    items = _sequence(field, value, f"a tuple of {kind.__name__}")
    for i, item in enumerate(items):
        if not isinstance(item, kind):
            raise ScenarioError(f"{field}[{i}]", f"expected a {kind.__name__}, got {_type_name(item)}")
    return tuple(items)


def _check_in_footprint(field: str, point: tuple[float, ...], size: tuple[float, ...]) -> None:
    """``point`` (x, y), body frame, must lie in the footprint of a main box of ``size``; the edge counts."""
    half_x, half_y = size[0] / 2, size[1] / 2
    if abs(point[0]) > half_x or abs(point[1]) > half_y:
        raise ScenarioError(
            field,
            f"({point[0]:g}, {point[1]:g}) lies outside the footprint "
            f"[{-half_x:g}, {half_x:g}] x [{-half_y:g}, {half_y:g}]",
        )


def _set(instance: object, name: str, value: object) -> None:
    """Store a normalised value (e.g. a list turned into a tuple of floats) on a frozen dataclass."""
    object.__setattr__(instance, name, value)


def solid_box_inertia(size: tuple[float, ...], mass_kg: float) -> tuple[float, float, float]:
    """Principal inertia (Ixx, Iyy, Izz), kg m^2, of a solid homogeneous box of full extents ``size`` (m)."""
    x, y, z = size
    return (mass_kg * (y * y + z * z) / 12, mass_kg * (x * x + z * z) / 12, mass_kg * (x * x + y * y) / 12)


# ---------------------------------------------------------------------------------------------------------
# The dataclasses.


@dataclass(frozen=True, slots=True)
class ObjectPart:
    """A box rigidly attached to the main box of a composite object; geometry only.

    ``size``: full extents (x, y, z), m, each in (0, 10]. ``position``: (x, y, z) of the part's centre
    relative to the main box's geometric centre, body frame, m.
    """

    size: tuple[float, float, float]
    position: tuple[float, float, float]

    def __post_init__(self) -> None:
        _set(self, "size", _box_size("size", self.size))
        _set(self, "position", _vector("position", self.position, 3))


@dataclass(frozen=True, slots=True)
class ObjectSpec:
    """The pushed object. ``mass_kg``, ``com_offset`` and ``inertia`` are ground truth for the simulator.

    ``shape``: "box" or "composite" (main box plus ``parts``). ``size``: full extents (x, y, z) of the main
    box, m, each in (0, 10]. ``mass_kg``: in (0, 1000]. ``com_offset``: (x, y) of the centre of mass, body
    frame, m, within the footprint. ``inertia``: principal moments (Ixx, Iyy, Izz) about the COM, kg m^2,
    each > 0 and satisfying the triangle inequality. ``reference_point``: (x, y) of p, the point whose pose
    is the state, body frame, m, within the footprint (edge included). ``initial_pose``: (x, y, yaw) of p
    in the world, m and rad. ``parts``: non-empty exactly when ``shape`` is "composite".
    A scenario file may omit ``inertia``; the parser then fills in ``solid_box_inertia(size, mass)``.
    """

    shape: str
    size: tuple[float, float, float]
    mass_kg: float
    com_offset: tuple[float, float]
    inertia: tuple[float, float, float]
    reference_point: tuple[float, float]
    initial_pose: tuple[float, float, float]
    parts: tuple[ObjectPart, ...] = ()

    def __post_init__(self) -> None:
        _choice("shape", self.shape, SHAPES)
        _set(self, "size", _box_size("size", self.size))
        _set(self, "mass_kg", _bounded("mass", self.mass_kg, 0, 1000))
        _set(self, "com_offset", _vector("com_offset", self.com_offset, 2))
        _check_in_footprint("com_offset", self.com_offset, self.size)
        inertia = _vector("inertia", self.inertia, 3)
        _set(self, "inertia", tuple(_positive(f"inertia[{i}]", m) for i, m in enumerate(inertia)))
        if 2 * max(self.inertia) > sum(self.inertia) * (1 + _TRIANGLE_SLACK):
            raise ScenarioError(
                "inertia",
                f"principal moments {self.inertia} violate the triangle inequality "
                "(each must be <= the sum of the other two)",
            )
        _set(self, "reference_point", _vector("reference_point", self.reference_point, 2))
        _check_in_footprint("reference_point", self.reference_point, self.size)
        _set(self, "initial_pose", _vector("initial_pose", self.initial_pose, 3))
        _set(self, "parts", _items("part", self.parts, ObjectPart))
        if self.shape == "box" and self.parts:
            raise ScenarioError("part", 'parts are only allowed with shape = "composite"')
        if self.shape == "composite" and not self.parts:
            raise ScenarioError("part", 'shape = "composite" needs at least one [[object.part]]')

    def footprint_about_p(self) -> tuple[float, float, float, float]:
        """Footprint rectangle (x_min, x_max, y_min, y_max), m, in the body frame with origin at p."""
        half_x, half_y = self.size[0] / 2, self.size[1] / 2
        px, py = self.reference_point
        return (-half_x - px, half_x - px, -half_y - py, half_y - py)

    def outline_about_p(self) -> tuple[Rect, ...]:
        """The whole footprint, body frame about p: the main box's rectangle, then each part's, m."""
        px, py = self.reference_point
        parts = tuple(
            (x - sx / 2 - px, x + sx / 2 - px, y - sy / 2 - py, y + sy / 2 - py)
            for (sx, sy, _), (x, y, _) in ((part.size, part.position) for part in self.parts)
        )
        return (self.footprint_about_p(), *parts)


@dataclass(frozen=True, slots=True)
class TerrainPatch:
    """An axis-aligned world rectangle with sliding friction coefficient ``friction`` in (0, 5].

    ``region``: (x_min, x_max, y_min, y_max), m, with min < max.
    """

    friction: float
    region: tuple[float, float, float, float]

    def __post_init__(self) -> None:
        _set(self, "friction", _bounded("friction", self.friction, 0, 5))
        x_min, x_max, y_min, y_max = _vector("region", self.region, 4)
        if not (x_min < x_max and y_min < y_max):
            raise ScenarioError("region", f"needs x_min < x_max and y_min < y_max, got {self.region}")
        _set(self, "region", (x_min, x_max, y_min, y_max))

    def contains(self, x: float, y: float) -> bool:
        """Whether the world point (x, y), m, is in the patch; the edge counts."""
        x_min, x_max, y_min, y_max = self.region
        return x_min <= x <= x_max and y_min <= y <= y_max


# TOML key -> dataclass field of TrajectorySpec, and which keys each kind requires and accepts.
_TRAJECTORY_FIELDS = {
    "kind": "kind",
    "times": "times_s",
    "yaw": "yaw",
    "points": "points",
    "center": "center",
    "radius": "radius_m",
    "start_angle": "start_angle_rad",
    "sweep": "sweep_rad",
    "amplitude": "amplitude",
    "laps": "laps",
    "yaw0": "yaw0_rad",
}
_TRAJECTORY_REQUIRED = {
    "waypoints": ("kind", "points", "times"),
    "line": ("kind", "points", "times"),
    "arc": ("kind", "center", "radius", "start_angle", "sweep", "times"),
    "figure8": ("kind", "center", "amplitude", "times"),
}
_TRAJECTORY_OPTIONAL = {
    "waypoints": ("yaw",),
    "line": ("yaw",),
    "arc": ("yaw", "yaw0"),
    "figure8": ("yaw", "laps", "yaw0"),
}


@dataclass(frozen=True, slots=True)
class TrajectorySpec:
    """The desired trajectory of p; :class:`protocol.trajectory.Trajectory` turns it into q_d(t).

    ``kind``: "waypoints", "line" (two waypoints), "arc" or "figure8". ``times_s``: strictly increasing,
    first >= 0, s; one per waypoint, or (t0, t1) for arc and figure8. ``yaw``: "given" or "tangent" (yaw
    follows the direction of travel). ``points``: waypoints (x, y, yaw), m and rad (yaw ignored when
    tangent). ``center``: (x, y), m. ``radius_m`` > 0; ``start_angle_rad``: angle of the start point seen
    from the centre; ``sweep_rad``: nonzero, signed (positive = counter-clockwise), at most one turn
    (2 pi). ``amplitude``: (ax, ay), m, > 0, the half extents of the figure eight; ``laps`` >= 1.
    ``yaw0_rad``: the constant yaw of an arc or figure eight with yaw "given". Fields a kind does not use
    keep their defaults.
    """

    kind: str
    times_s: tuple[float, ...]
    yaw: str = "given"
    points: tuple[tuple[float, float, float], ...] = ()
    center: tuple[float, float] | None = None
    radius_m: float | None = None
    start_angle_rad: float | None = None
    sweep_rad: float | None = None
    amplitude: tuple[float, float] | None = None
    laps: int = 1
    yaw0_rad: float = 0.0

    def __post_init__(self) -> None:
        _choice("kind", self.kind, TRAJECTORY_KINDS)
        _choice("yaw", self.yaw, YAW_MODES)
        self._check_fields_of_kind()
        times = _numbers("times", self.times_s)
        if any(b <= a for a, b in pairwise(times)):
            raise ScenarioError("times", f"must be strictly increasing, got {times}")
        if times and times[0] < 0:
            raise ScenarioError("times", f"first time must be >= 0, got {times[0]}")
        _set(self, "times_s", times)
        if self.kind in ("waypoints", "line"):
            self._check_waypoints()
        else:
            self._check_phase_path()

    def _check_fields_of_kind(self) -> None:
        allowed = _TRAJECTORY_REQUIRED[self.kind] + _TRAJECTORY_OPTIONAL[self.kind]
        defaults = {f.name: f.default for f in fields(self)}
        for key, name in _TRAJECTORY_FIELDS.items():
            value = getattr(self, name)
            if key in _TRAJECTORY_REQUIRED[self.kind] and value == defaults[name]:
                raise ScenarioError(key, f"required for kind {self.kind!r}")
            if key not in allowed and value != defaults[name]:
                raise ScenarioError(key, f"not used by kind {self.kind!r}")
        if self.yaw == "tangent" and self.yaw0_rad != defaults["yaw0_rad"]:
            raise ScenarioError("yaw0", 'only used with yaw = "given"')

    def _check_waypoints(self) -> None:
        rows = _sequence("points", self.points, "a list of [x, y, yaw] points")
        points = tuple(_vector(f"points[{i}]", row, 3) for i, row in enumerate(rows))
        if self.kind == "line" and len(points) != 2:
            raise ScenarioError("points", f"kind 'line' needs exactly 2 points, got {len(points)}")
        if len(points) < 2:
            raise ScenarioError("points", f"needs at least 2 points, got {len(points)}")
        if len(self.times_s) != len(points):
            raise ScenarioError(
                "times", f"expected {len(points)} times (one per point), got {len(self.times_s)}"
            )
        _set(self, "points", points)

    def _check_phase_path(self) -> None:
        if len(self.times_s) != 2:
            raise ScenarioError("times", f"expected 2 numbers [t0, t1], got {len(self.times_s)}")
        _set(self, "center", _vector("center", self.center, 2))
        _set(self, "yaw0_rad", _real("yaw0", self.yaw0_rad))
        if self.kind == "arc":
            _set(self, "radius_m", _positive("radius", self.radius_m))
            _set(self, "start_angle_rad", _real("start_angle", self.start_angle_rad))
            sweep = _real("sweep", self.sweep_rad)
            if sweep == 0.0:
                raise ScenarioError("sweep", "must be nonzero")
            if abs(sweep) > 2 * math.pi:
                problem = f"must be at most one turn (|sweep| <= 2 pi), got {sweep:g}: radians, not degrees"
                raise ScenarioError("sweep", problem)
            _set(self, "sweep_rad", sweep)
        else:
            amplitude = _vector("amplitude", self.amplitude, 2)
            _set(self, "amplitude", tuple(_positive(f"amplitude[{i}]", a) for i, a in enumerate(amplitude)))
            _set(self, "laps", _integer("laps", self.laps, 1))


DEFAULT_GOAL_TOLERANCE = (0.05, 0.05)
"""how near the goal the object must come to rest, (m, rad)"""


@dataclass(frozen=True, slots=True)
class GoalSpec:
    """Where the object's reference point p must end (``[goal]``, instead of a ``[trajectory]``): the
    coordinator plans the way there through the obstacles (``coordinator.course``).

    ``pose``: (x, y, yaw) of p, m and rad. ``tolerance``: (m, rad), > 0, how near the pose the object must
    come to rest. ``time_limit_s``: by when, s of simulated time, > 0 and at most the scenario's duration.
    """

    pose: tuple[float, float, float]
    time_limit_s: float
    tolerance: tuple[float, float] = DEFAULT_GOAL_TOLERANCE

    def __post_init__(self) -> None:
        _set(self, "pose", _vector("pose", self.pose, 3))
        _set(self, "time_limit_s", _bounded("time_limit", self.time_limit_s, 0, MAX_DURATION_S))
        tolerance = _vector("tolerance", self.tolerance, 2)
        _set(self, "tolerance", tuple(_positive(f"tolerance[{i}]", t) for i, t in enumerate(tolerance)))


@dataclass(frozen=True, slots=True)
class RobotSpec:
    """One robot of the team.

    ``id``: ``[a-z][a-z0-9_]{0,31}``. ``face``: the footprint face it pushes on, "-x", "+x", "-y" or "+y";
    ``UNPLACED`` (a file's robot without ``face``): the coordinator gives it a face and an offset.
    ``offset_m``: along that face from its centre, m (|offset| < half the face length, checked by
    :class:`Scenario`; 0 for a robot without a face). ``start``: (x, y, yaw) where it starts in the world,
    m and rad. ``join_at_s``: s, >= 0 (and < the scenario's duration); ``leave_at_s``: s, > ``join_at_s``,
    or None if it never leaves.
    """

    id: str
    face: str
    offset_m: float
    start: tuple[float, float, float]
    join_at_s: float
    leave_at_s: float | None = None

    def __post_init__(self) -> None:
        if not _ROBOT_ID.fullmatch(_string("id", self.id)):
            raise ScenarioError("id", f"must match [a-z][a-z0-9_]{{0,31}}, got {self.id!r}")
        if self.face != UNPLACED:
            _choice("face", self.face, FACES)
        _set(self, "offset_m", _real("offset", self.offset_m))
        if self.face == UNPLACED and self.offset_m != 0.0:
            raise ScenarioError(
                "offset", "a robot without a face is placed by the coordinator: give it no offset"
            )
        _set(self, "start", _vector("start", self.start, 3))
        _set(self, "join_at_s", _non_negative("join_at", self.join_at_s))
        if self.leave_at_s is not None:
            leave = _real("leave_at", self.leave_at_s)
            if leave <= self.join_at_s:
                raise ScenarioError("leave_at", f"must be > join_at ({self.join_at_s}), got {leave}")
            _set(self, "leave_at_s", leave)


@dataclass(frozen=True, slots=True)
class LoadDrop:
    """Event: a box load of ``mass_kg`` in (0, 100] is dropped onto the object at time ``at_s`` (s, >= 0).

    ``position``: (x, y) on the object, body frame, m, within the footprint (checked by :class:`Scenario`).
    ``size``: full extents (x, y, z) of the load, m, each in (0, 10].
    """

    at_s: float
    mass_kg: float
    position: tuple[float, float]
    size: tuple[float, float, float] = DEFAULT_LOAD_SIZE

    def __post_init__(self) -> None:
        _set(self, "at_s", _non_negative("at", self.at_s))
        _set(self, "mass_kg", _bounded("mass", self.mass_kg, 0, 100))
        _set(self, "position", _vector("position", self.position, 2))
        _set(self, "size", _box_size("size", self.size))


def _check_path_or_goal(trajectory: object, goal: object) -> None:
    """A scenario (or a task) has a trajectory or a goal, exactly one."""
    if trajectory is None and goal is None:
        raise ScenarioError("trajectory", "needs a [trajectory] or a [goal]")
    if trajectory is not None and goal is not None:
        raise ScenarioError("goal", "a scenario has a [trajectory] or a [goal], not both")
    if trajectory is not None and not isinstance(trajectory, TrajectorySpec):
        raise ScenarioError("trajectory", f"expected a TrajectorySpec, got {_type_name(trajectory)}")
    if goal is not None and not isinstance(goal, GoalSpec):
        raise ScenarioError("goal", f"expected a GoalSpec, got {_type_name(goal)}")


@dataclass(frozen=True, slots=True)
class Scenario:
    """One run. ``duration_s``: simulated time, s, in (0, 3600]. ``seed``: int >= 0 for every random draw.

    ``terrain``: at least one patch; later patches win where they overlap. ``robots``: at least one, unique
    ids. ``events``: stored sorted by time (stable, so simultaneous events keep their file order).
    ``robot_kind``: the kind the scenario is written for (its forces and sizes are that kind's), or None
    when it does not say (``quadteam run`` then takes the A1); a ``--robot`` flag overrides it.
    """

    name: str
    duration_s: float
    seed: int
    object: ObjectSpec
    terrain: tuple[TerrainPatch, ...]
    trajectory: TrajectorySpec | None
    """the desired trajectory of p, or None when the scenario has a ``goal`` instead"""
    robots: tuple[RobotSpec, ...]
    events: tuple[LoadDrop, ...] = ()
    robot_kind: Kind | None = None
    obstacles: tuple[Obstacle, ...] = ()
    goal: GoalSpec | None = None

    def __post_init__(self) -> None:
        _string("name", self.name)
        if self.robot_kind is not None:
            _set(self, "robot_kind", Kind(_choice("robot_kind", self.robot_kind, ROBOT_KINDS)))
        _set(self, "duration_s", _bounded("duration", self.duration_s, 0, MAX_DURATION_S))
        _integer("seed", self.seed, 0)
        if not isinstance(self.object, ObjectSpec):
            raise ScenarioError("object", f"expected an ObjectSpec, got {_type_name(self.object)}")
        _check_path_or_goal(self.trajectory, self.goal)
        if self.goal is not None and self.goal.time_limit_s > self.duration_s:
            limit = self.goal.time_limit_s
            raise ScenarioError(
                "goal.time_limit", f"{limit:g} s is after the duration ({self.duration_s:g} s)"
            )
        _set(self, "terrain", _items("terrain", self.terrain, TerrainPatch))
        if not self.terrain:
            raise ScenarioError("terrain", "needs at least one [[terrain]] patch")
        _set(self, "robots", _items("robot", self.robots, RobotSpec))
        self._check_robots()
        events = _items("event", self.events, LoadDrop)
        for i, event in enumerate(events):
            _bounded(f"event[{i}].at", event.at_s, 0, self.duration_s, closed_low=True)
            _check_in_footprint(f"event[{i}].position", event.position, self.object.size)
        _set(self, "events", tuple(sorted(events, key=lambda event: event.at_s)))
        _set(self, "obstacles", _items("obstacle", self.obstacles, Obstacle))
        if self.obstacles:
            self._check_course()

    def _check_course(self) -> None:
        """The object and the robots start clear of every obstacle, and the object fits at its goal (the
        path: :mod:`protocol.course`)."""
        footprint = Clearance(self.object.outline_about_p(), self.obstacles)
        i = footprint.hit(*self.object.initial_pose)
        if i is not None:
            what = self.obstacles[i].describe()
            raise ScenarioError(f"obstacle[{i}]", f"the object starts inside it ({what})")
        if self.goal is not None and (i := footprint.hit(*self.goal.pose)) is not None:
            what = self.obstacles[i].describe()
            raise ScenarioError("goal.pose", f"the object at its goal would stand in obstacle[{i}] ({what})")
        at_a_point = Clearance([_POINT], self.obstacles)
        for k, robot in enumerate(self.robots):
            i = at_a_point.hit(*robot.start)
            if i is not None:
                what = self.obstacles[i].describe()
                raise ScenarioError(f"robot[{k}].start", f"inside obstacle[{i}] ({what})")

    def _check_robots(self) -> None:
        if not self.robots:
            raise ScenarioError("robot", "needs at least one [[robot]]")
        first_index: dict[str, int] = {}
        for i, robot in enumerate(self.robots):
            if robot.id in first_index:
                raise ScenarioError(
                    f"robot[{i}].id",
                    f"duplicate id {robot.id!r} (first used by robot[{first_index[robot.id]}])",
                )
            first_index[robot.id] = i
            # A face normal to x runs along y, and the other way round (a robot without a face has none yet)
            face_length = self.object.size[1] if robot.face in ("-x", "+x") else self.object.size[0]
            if robot.face != UNPLACED and abs(robot.offset_m) >= face_length / 2:
                raise ScenarioError(
                    f"robot[{i}].offset",
                    f"|offset| must be < {face_length / 2:g} (half the length of face {robot.face}), "
                    f"got {robot.offset_m}",
                )
            if robot.join_at_s >= self.duration_s:
                raise ScenarioError(
                    f"robot[{i}].join_at", f"must be < duration ({self.duration_s}), got {robot.join_at_s}"
                )

    def friction_at(self, x: float, y: float) -> float | None:
        """Friction coefficient at world point (x, y), m: the last patch containing it, None if none does."""
        return next((patch.friction for patch in reversed(self.terrain) if patch.contains(x, y)), None)

    def with_overrides(self, seed: int | None = None, duration_s: float | None = None) -> Scenario:
        """A copy with the given seed and/or duration (s) replaced, validated like the original.

        A duration shorter than the scenario's timeline cuts it (:func:`cut_notes` says what went): events
        after it are dropped, robots that would join at or after it are dropped, and a ``leave_at`` at or
        after it is dropped (the robot stays to the end), and a goal's time limit after it comes down to it.
        """
        changes: dict[str, Any] = {} if seed is None else {"seed": seed}
        if duration_s is not None:
            end = _bounded("duration", duration_s, 0, MAX_DURATION_S)
            robots = tuple(
                r if r.leave_at_s is None or r.leave_at_s < end else replace(r, leave_at_s=None)
                for r in self.robots
                if r.join_at_s < end
            )
            events = tuple(e for e in self.events if e.at_s <= end)
            changes |= {"duration_s": end, "robots": robots, "events": events}
            if self.goal is not None and self.goal.time_limit_s > end:
                changes["goal"] = replace(self.goal, time_limit_s=end)
        return replace(self, **changes)


# ---------------------------------------------------------------------------------------------------------
# The parser: checks the shape of the TOML document (tables, keys) and lets the dataclasses check values.


@contextmanager
def _within(path: str) -> Iterator[None]:
    """Re-raise a dataclass's error with the TOML path of its table in front of the field."""
    try:
        yield
    except ScenarioError as exc:
        raise ScenarioError(f"{path}.{exc.field}", exc.problem) from exc


def _check_keys(
    path: str, table: Mapping[str, Any], required: tuple[str, ...], optional: tuple[str, ...]
) -> None:
    allowed = required + optional
    prefix = f"{path}." if path else ""
    for key in table:
        if key not in allowed:
            raise ScenarioError(f"{prefix}{key}", f"unknown key (allowed: {', '.join(allowed)})")
    for key in required:
        if key not in table:
            raise ScenarioError(f"{prefix}{key}", "missing required key")


def _table(path: str, value: object) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ScenarioError(path, f"expected a table, got {_type_name(value)}")
    return value


def _array_of_tables(path: str, value: object) -> list[Mapping[str, Any]]:
    if not isinstance(value, list):
        raise ScenarioError(path, f"expected an array of tables ([[{path}]]), got {_type_name(value)}")
    return [_table(f"{path}[{i}]", item) for i, item in enumerate(value)]


def _parse_part(path: str, table: Mapping[str, Any]) -> ObjectPart:
    _check_keys(path, table, ("size", "position"), ())
    with _within(path):
        return ObjectPart(size=table["size"], position=table["position"])


def _parse_object(table: Mapping[str, Any]) -> ObjectSpec:
    _check_keys(
        "object",
        table,
        ("shape", "size", "mass", "com_offset", "reference_point", "initial_pose"),
        ("inertia", "part"),
    )
    parts = tuple(
        _parse_part(f"object.part[{i}]", part)
        for i, part in enumerate(_array_of_tables("object.part", table.get("part", [])))
    )
    if "inertia" in table:
        inertia = table["inertia"]
    else:
        # The default needs a valid size and mass before ObjectSpec gets to check them.
        inertia = solid_box_inertia(
            _box_size("object.size", table["size"]), _bounded("object.mass", table["mass"], 0, 1000)
        )
    with _within("object"):
        return ObjectSpec(
            shape=table["shape"],
            size=table["size"],
            mass_kg=table["mass"],
            com_offset=table["com_offset"],
            inertia=inertia,
            reference_point=table["reference_point"],
            initial_pose=table["initial_pose"],
            parts=parts,
        )


def _parse_terrain(path: str, table: Mapping[str, Any]) -> TerrainPatch:
    _check_keys(path, table, ("friction", "region"), ())
    with _within(path):
        return TerrainPatch(friction=table["friction"], region=table["region"])


def _parse_trajectory(table: Mapping[str, Any]) -> TrajectorySpec:
    if "kind" not in table:
        raise ScenarioError("trajectory.kind", "missing required key")
    kind = _choice("trajectory.kind", table["kind"], TRAJECTORY_KINDS)
    _check_keys("trajectory", table, _TRAJECTORY_REQUIRED[kind], _TRAJECTORY_OPTIONAL[kind])
    with _within("trajectory"):
        return TrajectorySpec(**{_TRAJECTORY_FIELDS[key]: value for key, value in table.items()})


def _parse_robot(path: str, table: Mapping[str, Any]) -> RobotSpec:
    """A ``[[robot]]``: with ``face`` and ``offset``, or with neither (the coordinator places it)."""
    _check_keys(path, table, ("id", "start", "join_at"), ("face", "offset", "leave_at"))
    if ("face" in table) != ("offset" in table):
        given, missing = ("face", "offset") if "face" in table else ("offset", "face")
        why = f"needed with {given} (give both, or neither for a robot the coordinator places)"
        raise ScenarioError(f"{path}.{missing}", why)
    with _within(path):
        return RobotSpec(
            id=table["id"],
            face=table.get("face", UNPLACED),
            offset_m=table.get("offset", 0.0),
            start=table["start"],
            join_at_s=table["join_at"],
            leave_at_s=table.get("leave_at"),
        )


def _parse_event(path: str, table: Mapping[str, Any]) -> LoadDrop:
    _check_keys(path, table, ("at", "kind", "mass", "position"), ("size",))
    _choice(f"{path}.kind", table["kind"], EVENT_KINDS)
    with _within(path):
        return LoadDrop(
            at_s=table["at"],
            mass_kg=table["mass"],
            position=table["position"],
            size=table.get("size", DEFAULT_LOAD_SIZE),
        )


def _parse_obstacle(path: str, table: Mapping[str, Any]) -> Obstacle:
    _check_keys(path, table, ("shape", "center"), ("size", "radius", "yaw"))
    with _within(path):
        return Obstacle(
            shape=table["shape"],
            center=table["center"],
            size=table.get("size"),
            radius_m=table.get("radius"),
            yaw_rad=table.get("yaw", 0.0),
        )


def _parse(data: Mapping[str, Any]) -> Scenario:
    _check_keys(
        "",
        data,
        ("name", "duration", "seed", "object", "terrain", "robot"),
        ("trajectory", "goal", "event", "robot_kind", "obstacle"),
    )
    return Scenario(
        name=data["name"],
        duration_s=data["duration"],
        seed=data["seed"],
        object=_parse_object(_table("object", data["object"])),
        terrain=tuple(
            _parse_terrain(f"terrain[{i}]", t)
            for i, t in enumerate(_array_of_tables("terrain", data["terrain"]))
        ),
        trajectory=_parse_path(data),
        robots=tuple(
            _parse_robot(f"robot[{i}]", t) for i, t in enumerate(_array_of_tables("robot", data["robot"]))
        ),
        events=tuple(
            _parse_event(f"event[{i}]", t)
            for i, t in enumerate(_array_of_tables("event", data.get("event", [])))
        ),
        robot_kind=data.get("robot_kind"),
        obstacles=_parse_obstacles(data),
        goal=_parse_goal(data),
    )


def _parse_obstacles(data: Mapping[str, Any]) -> tuple[Obstacle, ...]:
    return tuple(
        _parse_obstacle(f"obstacle[{i}]", t)
        for i, t in enumerate(_array_of_tables("obstacle", data.get("obstacle", [])))
    )


def _parse_path(data: Mapping[str, Any]) -> TrajectorySpec | None:
    """The document's ``[trajectory]``, None without one."""
    return _parse_trajectory(_table("trajectory", data["trajectory"])) if "trajectory" in data else None


def _parse_goal(data: Mapping[str, Any]) -> GoalSpec | None:
    """The document's ``[goal]``, None without one."""
    if "goal" not in data:
        return None
    table = _table("goal", data["goal"])
    _check_keys("goal", table, ("pose", "time_limit"), ("tolerance",))
    with _within("goal"):
        return GoalSpec(
            pose=table["pose"],
            time_limit_s=table["time_limit"],
            tolerance=table.get("tolerance", DEFAULT_GOAL_TOLERANCE),
        )


def parse_scenario(data: Mapping[str, Any], source: str = "<scenario>") -> Scenario:
    """Validate a decoded TOML document. An error gets the note ``in <source>`` (shown in tracebacks)."""
    try:
        return _parse(data)
    except ScenarioError as exc:
        exc.add_note(f"in {source}")
        raise


def check_trajectory_ends_in_time(scenario: Scenario) -> None:
    """Raise ScenarioError naming ``trajectory.times[k]`` if the trajectory ends after the duration: the run
    would stop before the path does, a mistake in a scenario file.

    Not part of loading: a run cut short on purpose (``--duration``, the tests' short runs of a long path,
    a run folder's ``scenario.toml`` that says the duration that ran) is a valid scenario. ``quadteam run``
    and ``quadteam compare`` check the file as written, before their overrides.
    """
    times = scenario.trajectory.times_s if scenario.trajectory is not None else ()
    if times and times[-1] > scenario.duration_s:
        raise ScenarioError(
            f"trajectory.times[{len(times) - 1}]",
            f"the trajectory ends at {times[-1]:g} s, after the scenario's duration "
            f"({scenario.duration_s:g} s)",
        )


def cut_notes(written: Scenario, ran: Scenario) -> list[str]:
    """What of ``written`` the shorter duration of ``ran`` (:meth:`Scenario.with_overrides`) left out, one
    line each; empty when nothing was cut."""
    notes = []
    kept = {r.id: r for r in ran.robots}
    for robot in written.robots:
        if robot.id not in kept:
            notes.append(f"robot {robot.id} joins at {robot.join_at_s:g} s: not run")
        elif robot.leave_at_s is not None and kept[robot.id].leave_at_s is None:
            notes.append(f"robot {robot.id} leaves at {robot.leave_at_s:g} s: stays to the end")
    for event in written.events[len(ran.events) :]:
        notes.append(f"load of {event.mass_kg:g} kg dropped at {event.at_s:g} s: not dropped")
    return notes


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (a built-in's path: ``scenarios.resolve``).

    A missing or unreadable file, bytes that are not UTF-8 and a TOML syntax error all raise ScenarioError
    with the file's path as the field.
    """
    return parse_scenario(_read_toml(Path(path)), source=str(path))


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with path.open("rb") as file:
            return tomllib.load(file)
    except OSError as exc:
        raise ScenarioError(str(path), f"cannot read scenario file ({exc.strerror})") from exc
    except UnicodeDecodeError as exc:
        raise ScenarioError(str(path), f"not UTF-8 text ({exc.reason})") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(str(path), f"TOML syntax error: {exc}") from exc


@dataclass(frozen=True, slots=True)
class Task:
    """What a scenario tells the team (the coordinator): its name, duration, desired trajectory or goal, and
    the course's obstacles (the map).

    Built by :func:`load_task`, which never parses the object's table, so its ground truth (mass, COM,
    inertia) and the terrain's friction are not read by the processes that must not know them.
    """

    name: str
    duration_s: float
    trajectory: TrajectorySpec | None
    goal: GoalSpec | None = None
    obstacles: tuple[Obstacle, ...] = ()
    seed: int = 0
    """the scenario's, which seeds the coordinator's path planner"""
    start_faces: tuple[str, ...] = ()
    """the faces the robots that start the run name (``UNPLACED`` for one the coordinator places): which
    way the team can push the object along the first plan to a goal"""

    def __post_init__(self) -> None:
        _check_path_or_goal(self.trajectory, self.goal)
        _integer("seed", self.seed, 0)
        for i, name in enumerate(self.start_faces):
            if name not in (*FACES, UNPLACED):
                expected = f"one of {list(FACES)} or none"
                raise ScenarioError(f"start_faces[{i}]", f"must be {expected}, got {name!r}")


def load_task(path: str | Path) -> Task:
    """The task part of a scenario file, validated like :func:`load_scenario` does."""
    data = _read_toml(Path(path))
    for key in ("name", "duration", "seed"):
        if key not in data:
            raise ScenarioError(key, "missing required key")
    name = _string("name", data["name"])
    duration = _bounded("duration", data["duration"], 0.0, MAX_DURATION_S)
    robots = (
        _parse_robot(f"robot[{i}]", t) for i, t in enumerate(_array_of_tables("robot", data.get("robot", [])))
    )
    faces = tuple(robot.face for robot in robots if robot.join_at_s == 0.0)
    return Task(
        name, duration, _parse_path(data), _parse_goal(data), _parse_obstacles(data), data["seed"], faces
    )


@dataclass(frozen=True, slots=True)
class Roster:
    """What a scenario tells a robot agent: its name and its robots (faces, offsets, starts, join and leave).

    Built by :func:`load_roster`, which, like :func:`load_task`, never parses the object's table or the
    terrain: an agent does not read the ground truth. The robots' offsets are checked against the object's
    faces by the simulator, which loads the whole scenario.
    """

    name: str
    robots: tuple[RobotSpec, ...]


def load_roster(path: str | Path) -> Roster:
    """The robots of a scenario file, each validated as :func:`load_scenario` does."""
    data = _read_toml(Path(path))
    for key in ("name", "robot"):
        if key not in data:
            raise ScenarioError(key, "missing required key")
    name = _string("name", data["name"])
    robots = tuple(
        _parse_robot(f"robot[{i}]", table) for i, table in enumerate(_array_of_tables("robot", data["robot"]))
    )
    if not robots:
        raise ScenarioError("robot", "needs at least one [[robot]]")
    ids = [r.id for r in robots]
    if len(set(ids)) != len(ids):
        raise ScenarioError("robot", f"duplicate ids in {ids}")
    return Roster(name=name, robots=robots)


# ---------------------------------------------------------------------------------------------------------
# The writer: a Scenario as the TOML text the parser reads back as it.


def _value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise TypeError(f"no TOML for {type(value).__name__}")


def _pairs(header: str, pairs: list[tuple[str, object]]) -> list[str]:
    return ["", header, *(f"{key} = {_value(value)}" for key, value in pairs if value is not None)]


def scenario_toml(scenario: Scenario, header: str = "") -> str:
    """The TOML text of ``scenario`` that :func:`parse_scenario` reads back as an equal Scenario (``header``:
    comment lines on top). The object's inertia is written only when it is not a solid box's (the parser's
    default)."""
    obj = scenario.object
    lines = [header] if header else []
    lines += [f"name = {_value(scenario.name)}", f"duration = {_value(scenario.duration_s)}",
              f"seed = {scenario.seed}"]  # fmt: skip
    if scenario.robot_kind is not None:
        lines.append(f"robot_kind = {_value(scenario.robot_kind.value)}")
    inertia = None if obj.inertia == solid_box_inertia(obj.size, obj.mass_kg) else obj.inertia
    lines += _pairs("[object]", [("shape", obj.shape), ("size", obj.size), ("mass", obj.mass_kg),
                                 ("com_offset", obj.com_offset), ("inertia", inertia),
                                 ("reference_point", obj.reference_point),
                                 ("initial_pose", obj.initial_pose)])  # fmt: skip
    for part in obj.parts:
        lines += _pairs("[[object.part]]", [("size", part.size), ("position", part.position)])
    for patch in scenario.terrain:
        lines += _pairs("[[terrain]]", [("friction", patch.friction), ("region", patch.region)])
    if (t := scenario.trajectory) is not None:
        pairs: list[tuple[str, object]] = [("kind", t.kind)]
        if t.kind in ("line", "waypoints"):
            pairs += [("points", t.points)]
        else:
            pairs += [("center", t.center), ("radius", t.radius_m), ("start_angle", t.start_angle_rad),
                      ("sweep", t.sweep_rad), ("amplitude", t.amplitude)]  # fmt: skip
            if t.kind == "figure8":
                pairs.append(("laps", t.laps))
            if t.yaw == "given":
                pairs.append(("yaw0", t.yaw0_rad))
        pairs += [("times", t.times_s), ("yaw", t.yaw)]
        lines += _pairs("[trajectory]", pairs)
    if (g := scenario.goal) is not None:
        lines += _pairs(
            "[goal]", [("pose", g.pose), ("tolerance", g.tolerance), ("time_limit", g.time_limit_s)]
        )
    for robot in scenario.robots:
        place = [("face", robot.face), ("offset", robot.offset_m)] if robot.face != UNPLACED else []
        when = [("start", robot.start), ("join_at", robot.join_at_s), ("leave_at", robot.leave_at_s)]
        lines += _pairs("[[robot]]", [("id", robot.id), *place, *when])
    for event in scenario.events:
        lines += _pairs("[[event]]", [("at", event.at_s), ("kind", "drop_load"), ("mass", event.mass_kg),
                                      ("position", event.position), ("size", event.size)])  # fmt: skip
    for obstacle in scenario.obstacles:
        yaw = obstacle.yaw_rad if obstacle.size is not None else None
        lines += _pairs("[[obstacle]]", [("shape", obstacle.shape.value), ("center", obstacle.center),
                                         ("size", obstacle.size), ("radius", obstacle.radius_m),
                                         ("yaw", yaw)])  # fmt: skip
    return "\n".join(lines) + "\n"
