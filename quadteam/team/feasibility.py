"""Whether a team of robots can do what a scenario asks: room on the faces, clear starts, and the pushes
the path needs.

The robots' kind (so their width, length and push limit) is known only when the run starts, so these take it
as arguments. The contact slots are the coordinator's own (``coordinator/slots.py``): the push a team can give
is judged where the allocation QP may put its contact points.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from itertools import pairwise

import numpy as np

from coordinator.demand import GRID, path_demand, sliding_wrench
from coordinator.placement import Newcomer, Place, Placed, Spacing, place_team
from coordinator.slots import EDGE_MARGIN_M, ROBOT_SPACING_M, SIDE_CLEARANCE_M, Seat, slots
from protocol.errors import ScenarioError
from protocol.geometry import face, rotation
from protocol.scenario import ObjectSpec, RobotSpec, Scenario, TrajectorySpec
from protocol.schema import UNPLACED
from protocol.trajectory import Trajectory

GRAVITY_MPS2 = 9.81
PUSH_WARNING_FRACTION = 0.1
"""warn when more than this fraction of the wrench a path needs is out of the team's reach"""
_FIT_SLACK_M = 1e-9


def loaded_mass_kg(scenario: Scenario, t_s: float) -> float:
    """The object's mass plus the loads dropped on it by ``t_s``, kg."""
    return scenario.object.mass_kg + sum(e.mass_kg for e in scenario.events if e.at_s <= t_s)


def check_team_fits(scenario: Scenario, robot_width_m: float, robot_length_m: float | None = None) -> None:
    """Raise ScenarioError if the robots, each ``robot_width_m`` (m, > 0) wide, cannot take their places.

    On each face, a robot needs a slot of its width centred on its contact point (its offset): the slots
    must fit in the face's length together (each end may overhang by half a width, as a contact point may
    be at the end), and neighbouring offsets must be at least a width apart. A
    robot's start (its base, a disc of the robot's width) must be clear of the object's footprint where the
    object is meant to be when the robot joins (at t = 0: its initial pose), and clear of the starts of
    robots joining at the same time. With ``robot_length_m`` (m, along its heading, the push plate
    included), each robot is also a ``length x width`` rectangle at its start pose, which must not overlap
    the object's footprint nor another robot's rectangle.
    """
    width = _positive_m("robot_width", robot_width_m)
    footprint = scenario.object.footprint_about_p()
    by_face: dict[str, list[tuple[int, RobotSpec]]] = {}
    for i, robot in enumerate(scenario.robots):
        if robot.face != UNPLACED:  # the coordinator places the others where there is room
            by_face.setdefault(robot.face, []).append((i, robot))
    for face_name, members in by_face.items():
        length = 2 * face(footprint, face_name).half_length_m
        names = _join_names([robot.id for _, robot in members])
        # a contact point may be at the very end of a face, so a slot may overhang it by half a width
        if (len(members) - 1) * width > length + _FIT_SLACK_M:
            raise ScenarioError(
                "robot",
                f"robots {names} on face {face_name} do not fit: {len(members)} robots {width:.2f} m wide "
                f"need {len(members) * width:.2f} m, the face is {length:.2f} m long (a slot may overhang "
                "each end by half a width)",
            )
        ordered = sorted(members, key=lambda item: item[1].offset_m)
        for (_, a), (j, b) in pairwise(ordered):
            if b.offset_m - a.offset_m < width - _FIT_SLACK_M:
                raise ScenarioError(
                    f"robot[{j}].offset",
                    f"robots {a.id} and {b.id} on face {face_name} are {b.offset_m - a.offset_m:.2f} m apart "
                    f"(offsets {a.offset_m:g} and {b.offset_m:g}), less than a robot's width "
                    f"({width:.2f} m): their slots overlap",
                )
    _check_starts(scenario, width)
    if robot_length_m is not None:
        _check_footprints(scenario, width, _positive_m("robot_length", robot_length_m))


def _positive_m(field: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise ScenarioError(field, f"must be a finite number > 0, got {value}")
    return float(value)


def checked_path(scenario: Scenario) -> Trajectory:
    """The path the checks look along: the scenario's trajectory or, for a goal, the straight way from the
    object's start to it by the time limit (the coordinator plans the real way only when the run starts)."""
    if scenario.trajectory is not None:
        return Trajectory.from_spec(scenario.trajectory)
    assert scenario.goal is not None
    line = (scenario.object.initial_pose, scenario.goal.pose)
    spec = TrajectorySpec(kind="line", times_s=(0.0, scenario.goal.time_limit_s), points=line)
    return Trajectory.from_spec(spec)


def _object_pose_at(scenario: Scenario, t_s: float) -> tuple[float, float, float]:
    """Where the object is at ``t_s``: at t = 0 its initial pose, later where its trajectory wants it."""
    if t_s <= 0.0:
        x, y, yaw = scenario.object.initial_pose
        return (x, y, yaw)
    q = checked_path(scenario).sample(t_s).q
    return (float(q[0]), float(q[1]), float(q[2]))


def _rectangle(center: tuple[float, float], yaw: float, half: tuple[float, float]) -> np.ndarray:
    """The 4 corners (4, 2) of a ``2 half[0] x 2 half[1]`` rectangle at ``center`` turned by ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * np.array(half)  # (4, 2)
    return local @ np.array([[c, s], [-s, c]]) + np.array(center)  # (4, 2)


def _overlap_m(a: np.ndarray, b: np.ndarray) -> float:
    """How deep two convex polygons (corners (k, 2)) overlap, m: > 0 when they do (separating axes)."""
    depth = math.inf
    for poly in (a, b):
        for edge in np.diff(np.vstack([poly, poly[:1]]), axis=0):
            axis = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
            pa, pb = a @ axis, b @ axis
            depth = min(depth, min(pa.max(), pb.max()) - max(pa.min(), pb.min()))
    return depth


def _check_footprints(scenario: Scenario, width: float, length: float) -> None:
    x0, x1, y0, y1 = scenario.object.footprint_about_p()
    half = (length / 2, width / 2)
    robots = [(i, r, _rectangle(r.start[:2], r.start[2], half)) for i, r in enumerate(scenario.robots)]
    for i, robot, body in robots:
        px, py, yaw = _object_pose_at(scenario, robot.join_at_s)
        c, s = math.cos(yaw), math.sin(yaw)
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2  # the footprint's centre, object frame about p
        centre = (px + c * cx - s * cy, py + s * cx + c * cy)
        obj = _rectangle(centre, yaw, ((x1 - x0) / 2, (y1 - y0) / 2))
        if _overlap_m(body, obj) > _FIT_SLACK_M:
            raise ScenarioError(
                f"robot[{i}].start",
                f"robot {robot.id} ({length:.2f} x {width:.2f} m) at {list(robot.start)} overlaps the "
                f"object's footprint where the object is at t = {robot.join_at_s:g} s",
            )
    for (_, a, body_a), (j, b, body_b) in itertools.combinations(robots, 2):
        if a.join_at_s == b.join_at_s and _overlap_m(body_a, body_b) > _FIT_SLACK_M:
            raise ScenarioError(
                f"robot[{j}].start",
                f"robots {a.id} and {b.id} ({length:.2f} x {width:.2f} m each) overlap at their starts "
                f"{list(a.start)} and {list(b.start)}",
            )


def _check_starts(scenario: Scenario, width: float) -> None:
    x0, x1, y0, y1 = scenario.object.footprint_about_p()
    for i, robot in enumerate(scenario.robots):
        pose = _object_pose_at(scenario, robot.join_at_s)
        c, s = math.cos(pose[2]), math.sin(pose[2])
        dx, dy = robot.start[0] - pose[0], robot.start[1] - pose[1]
        bx, by = c * dx + s * dy, -s * dx + c * dy  # the start in the object's frame about p
        gap = math.hypot(max(x0 - bx, 0.0, bx - x1), max(y0 - by, 0.0, by - y1))
        if gap < width / 2 - _FIT_SLACK_M:
            raise ScenarioError(
                f"robot[{i}].start",
                f"robot {robot.id} starts {gap:.2f} m from the object's footprint (where the object is "
                f"meant to be at t = {robot.join_at_s:g} s), inside or closer than half its width "
                f"({width / 2:.2f} m)",
            )
    for (_, a), (j, b) in itertools.combinations(enumerate(scenario.robots), 2):
        distance = math.hypot(a.start[0] - b.start[0], a.start[1] - b.start[1])
        if a.join_at_s == b.join_at_s and distance < width - _FIT_SLACK_M:
            raise ScenarioError(
                f"robot[{j}].start",
                f"robots {a.id} and {b.id} start {distance:.2f} m apart, less than a robot's width "
                f"({width:.2f} m)",
            )


def _join_names(names: Sequence[str]) -> str:
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"


@dataclass(frozen=True, slots=True)
class PushShortfall:
    """The moment of a trajectory at which a team can give the least of the wrench the path needs.

    ``t_s``: when, s. ``fraction``: |w - A F| / |w| of the needed wrench w (object frame about p, moment
    divided by the footprint's half diagonal so it weighs like a force) that the best forces F in
    [0, push limit] leave out; 0 when the whole path is within reach. ``residual``: w - A F, (N, N, N).
    ``yaw_rad``: the desired yaw at ``t_s``. ``needed``: w, (N, N, N).
    """

    t_s: float
    fraction: float
    residual: tuple[float, float, float]
    yaw_rad: float
    needed: tuple[float, float, float]


def _pressure_grid(obj: ObjectSpec) -> tuple[np.ndarray, np.ndarray]:
    """Points of the footprint about p, (k, 2) m, and their shares of the weight, (k,), summing to 1.

    The pressure is linear across the footprint with its centroid at the centre of mass,
    w(x, y) = 1 + 12 (c_x x / L_x^2 + c_y y / L_y^2) about the box centre, clipped at 0 (a COM far off
    centre lifts the far edge).
    """
    nx, ny = GRID
    lx, ly = obj.size[0], obj.size[1]
    gx = (np.arange(nx) + 0.5) / nx * lx - lx / 2
    gy = (np.arange(ny) + 0.5) / ny * ly - ly / 2
    x, y = (a.ravel() for a in np.meshgrid(gx, gy))
    cx, cy = obj.com_offset
    weight = np.clip(1 + 12 * (cx * x / lx**2 + cy * y / ly**2), 0.0, None)  # (k,)
    points = np.stack([x - obj.reference_point[0], y - obj.reference_point[1]], axis=1)  # (k, 2)
    return points, weight / weight.sum()


def needed_wrench(
    obj: ObjectSpec, mass_kg: float, mu: float, qd_body: np.ndarray, qdd_body: np.ndarray, margin: float = 1.0
) -> np.ndarray:
    """The push wrench (F_x, F_y, M), N and N m, object frame about p, that moves the object as asked.

    ``margin`` times the quasi-static Coulomb sliding of the footprint (``coordinator.demand.sliding_wrench``
    with the pressure of :func:`_pressure_grid` and mu m g), plus the inertia of a box of ``mass_kg`` about
    the COM, [m a_c; I w_dot + r_c x m a_c]. ``qd_body``, ``qdd_body``: (3,) velocity and acceleration of p
    in the object frame (m/s, rad/s; m/s^2, rad/s^2).
    """
    points, weight = _pressure_grid(obj)
    sliding = sliding_wrench(points, weight, qd_body, mu * mass_kg * GRAVITY_MPS2)
    omega = qd_body[2]
    com = np.array(obj.com_offset) - np.array(obj.reference_point)  # (2,)
    alpha = qdd_body[2]
    a_com = qdd_body[:2] + alpha * np.array([-com[1], com[0]]) - omega**2 * com  # (2,)
    inertia = mass_kg * (obj.size[0] ** 2 + obj.size[1] ** 2) / 12
    force = margin * sliding[:2] + mass_kg * a_com
    torque = margin * sliding[2] + inertia * alpha + mass_kg * float(com[0] * a_com[1] - com[1] * a_com[0])
    return np.array([force[0], force[1], torque])


def push_shortfall(
    scenario: Scenario,
    push_limit_n: float | None = None,
    margin: float = 1.0,
    samples: int = 41,
    sliding: bool = False,
    width_m: float = 0.0,
) -> PushShortfall:
    """The worst of ``samples`` instants of the motion for the scenario's team (the robots present then).

    Robot i pushes with F_i n_i at its face's nominal contact point r_i (object frame about p); the team
    gives A F with A's column i = [n_i; (r_i x n_i) / h] (h: half diagonal). F solves the bounded least
    squares min |A F - w| s.t. 0 <= F_i <= ``push_limit_n`` (N; None for no limit, which asks only whether
    the directions are there), w from :func:`needed_wrench` with the loads dropped by then and the friction
    of the patch under p. With ``sliding`` each robot's contact point may be anywhere on its slot (the
    coordinator's, ``coordinator.slots.slots``, for robots ``width_m`` wide), as the allocation QP moves
    them: the robot then has two columns, its slot's ends; without, contact points stay at their nominal
    offsets, so a team that needs to slide them counts as short (the generator wants that margin).
    """
    from scipy.optimize import lsq_linear, nnls

    trajectory = checked_path(scenario)
    obj = scenario.object
    footprint = obj.footprint_about_p()
    half_diagonal = 0.5 * math.hypot(obj.size[0], obj.size[1])
    mu_max = max(patch.friction for patch in scenario.terrain)
    worst = PushShortfall(trajectory.start_s, 0.0, (0.0, 0.0, 0.0), float(trajectory.sample(0.0).q[2]),
                          (0.0, 0.0, 0.0))  # fmt: skip
    team = placed_team(scenario, width_m)
    for t in np.linspace(trajectory.start_s, trajectory.end_s, samples)[1:-1]:
        sample = trajectory.sample(float(t))
        c, s = math.cos(sample.q[2]), math.sin(sample.q[2])
        to_body = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        mass = loaded_mass_kg(scenario, float(t))
        mu = scenario.friction_at(sample.q[0], sample.q[1]) or mu_max
        needed = needed_wrench(obj, mass, mu, to_body @ sample.qd, to_body @ sample.qdd, margin)
        needed[2] /= half_diagonal
        norm = float(np.linalg.norm(needed))
        if norm < 1e-9:
            continue
        present = [r for r in team if r.join_at_s <= t and (r.leave_at_s is None or t < r.leave_at_s)]
        if present:
            slot = slots(footprint, (Seat(r.id, r.face, r.offset_m, width_m) for r in present))
            columns = [
                _push_column(f.point(d), f.normal, half_diagonal)
                for robot in present
                for f in (face(footprint, robot.face),)
                for d in (slot[robot.id] if sliding else (robot.offset_m,))
            ]
            a = np.array(columns).T  # (3, n)
            forces = nnls(a, needed)[0]
            # the bounded solver is slower by far: only when the unbounded one asks too much of a robot
            if push_limit_n is not None and forces.max() > push_limit_n:
                forces = lsq_linear(a, needed, bounds=(0.0, push_limit_n), method="bvls").x
            residual = needed - a @ forces
        else:
            residual = needed
        fraction = float(np.linalg.norm(residual)) / norm
        if fraction > worst.fraction:
            worst = PushShortfall(float(t), fraction, tuple(residual.tolist()), float(sample.q[2]),
                                  tuple(needed.tolist()))  # fmt: skip
    return worst


def _push_column(point: np.ndarray, normal: np.ndarray, half_diagonal: float) -> list[float]:
    """[n; (r x n) / h]: the wrench of a unit push along ``normal`` at ``point`` (object frame about p)."""
    return [normal[0], normal[1], (point[0] * normal[1] - point[1] * normal[0]) / half_diagonal]


def push_direction_warnings(
    scenario: Scenario, width_m: float = 0.0, threshold: float = PUSH_WARNING_FRACTION
) -> list[str]:
    """What to tell the user when the path needs a push the team's faces cannot give (empty when none).

    Ignores the robots' push limits and lets contact points of robots ``width_m`` wide slide on their
    slots, as the allocation QP does: the question is whether the directions exist at all (see
    :func:`push_shortfall`). A goal's way is planned only once the run starts: nothing to say of it.
    """
    if scenario.trajectory is None:
        return []
    worst = push_shortfall(scenario, sliding=True, width_m=width_m)
    if worst.fraction <= threshold:
        return []
    fx, fy, m = worst.residual
    if math.hypot(fx, fy) >= abs(m):
        axis = max((("+x", fx), ("-x", -fx), ("+y", fy), ("-y", -fy)), key=lambda item: item[1])[0]
        heading = math.degrees(math.atan2(fy, fx) + worst.yaw_rad)
        wanted = f"a push toward {axis} in the object's frame (world heading {heading:.0f} deg)"
    else:
        turn = "counter-clockwise" if m > 0 else "clockwise"
        wanted = f"a {turn} moment about p (a turn with no moment arm)"
    pushes: dict[str, list[str]] = {}
    for robot in scenario.robots:
        pushes.setdefault(_PUSH_DIRECTION[robot.face], []).append(robot.id)
    team = "; ".join(f"toward {d}: {_join_names(ids)}" for d, ids in sorted(pushes.items()))
    return [
        f"trajectory: at t = {worst.t_s:.1f} s the path needs {wanted} that no robot can give (the robots "
        f"push {team}); {100 * worst.fraction:.0f} % of the wrench it needs is out of reach. The team will "
        "give the closest wrench it can (the allocation QP's least-squares residual), so the object will "
        "drift off the path there"
    ]


# a robot on a face pushes along the face's inward normal; one without a face, where it is placed
_PUSH_DIRECTION = {"-x": "+x", "+x": "-x", "-y": "+y", "+y": "-y", UNPLACED: "where the coordinator puts it"}


def placed_team(scenario: Scenario, width_m: float = 0.0) -> tuple[RobotSpec, ...]:
    """The scenario's robots as the checks take them: robots without a face where the coordinator's
    placement (``coordinator.placement.place_team``) puts robots ``width_m`` wide, all of one push limit,
    when they join, together with those joining at the same time and beside the robots placed before (in
    the order they join, then by id, as the coordinator sees them): for the rest of the path, from their
    starts."""
    trajectory = checked_path(scenario)
    footprint = scenario.object.footprint_about_p()
    spacing = Spacing(ROBOT_SPACING_M, SIDE_CLEARANCE_M, EDGE_MARGIN_M)
    placed = {r.id: r for r in scenario.robots if r.face != UNPLACED}
    unplaced = sorted((r for r in scenario.robots if r.face == UNPLACED), key=lambda r: (r.join_at_s, r.id))
    for join_at_s, group in itertools.groupby(unplaced, key=lambda r: r.join_at_s):
        robots = list(group)
        q = trajectory.sample(join_at_s).q
        to_body = rotation(float(q[2])).T
        # equal limits: which places serve the path best does not depend on their size
        taken = [Placed(Place(r.face, r.offset_m), width_m, 1.0) for r in placed.values()]
        arriving = [Newcomer(width_m, 1.0, to_body @ (np.asarray(r.start[:2]) - q[:2])) for r in robots]
        heading = to_body @ trajectory.way_to_go(join_at_s, q)
        demand = path_demand(footprint, trajectory, join_at_s)
        for robot, place in zip(
            robots, place_team(footprint, heading, taken, arriving, spacing, demand), strict=True
        ):
            placed[robot.id] = replace(robot, face=place.face, offset_m=place.offset_m)
    return tuple(placed[r.id] for r in scenario.robots)
