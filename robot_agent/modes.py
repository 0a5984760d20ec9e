"""The approach / engage / push machine every robot kind runs (paper section III-D), and where it aims.

Given the allocation's contact point on the object, the robot aims its base at ``touching`` (the plate on the
contact point) and first at ``pre``, ``standoff_m`` out from it along the face normal. The transitions:

- ``idle``/``approach`` -> ``approach`` while far from ``pre`` (position or yaw) and not touching, else
  ``engage``;
- ``engage`` -> ``push`` when the (debounced) contact is on;
- ``push`` -> ``engage`` when contact has been off for longer than ``lost_after_s``;
- ``engage`` -> ``approach`` when it is astray: more than ``reapproach_dist_m`` to the side of its contact
  point, more than two standoffs behind it, or turned more than ``REENGAGE_YAW_RAD`` from the normal;
- any mode -> ``approach`` when the allocation names another face (the coordinator moved the robot): the
  contact it still feels is the old face's, so it is not believed until it has been lost once
  (:class:`FaceFollower`).

A base that cannot reach its lane in a straight line (it is beside or beyond the object) walks around it
(:func:`detour_aim`, ``robot_agent.route``), clear of the object and of the robots at its faces.

A kind's own controller decides ``idle`` (no allocation, settling) and ``fallen``, and what each mode
commands.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from protocol.geometry import face
from protocol.messages import AgentMode, RobotAllocation
from robot_agent.route import blocked, enters, inflate, inside, route, within

REENGAGE_YAW_RAD = 0.5
"""engage gives up and approaches again when turned this far from the push direction, rad"""


class ModeLimits(Protocol):
    """The thresholds of the machine, which each kind's gains carry (m, rad, s)."""

    @property
    def standoff_m(self) -> float: ...
    @property
    def arrive_tol_m(self) -> float: ...
    @property
    def arrive_tol_rad(self) -> float: ...
    @property
    def lost_after_s(self) -> float: ...
    @property
    def reapproach_dist_m(self) -> float: ...


@dataclass(frozen=True, slots=True)
class ContactTarget:
    """Where a robot's allocation asks it to be, world frame (vectors (2,), m and m/s)."""

    normal: np.ndarray
    """the push direction"""
    tangent: np.ndarray
    """along the face"""
    contact_point: np.ndarray
    contact_velocity: np.ndarray
    """of the contact point, as the object moves"""
    yaw_rad: float
    """the base's heading along the normal"""
    touching: np.ndarray
    """the base position with the plate on the contact point"""
    pre: np.ndarray
    """the pre-contact base position, standoff out along the normal"""

    def offsets(self, position: np.ndarray, yaw_rad: float) -> Offsets:
        """Where the base at ``position`` (2,) heading ``yaw_rad`` is relative to this target (plain floats:
        a handful of products of 2-vectors)."""
        p_x, p_y = np.asarray(position, float).tolist()[:2]
        (touch_x, touch_y), (pre_x, pre_y) = self.touching.tolist(), self.pre.tolist()
        (n_x, n_y), (t_x, t_y) = self.normal.tolist(), self.tangent.tolist()
        rel_x, rel_y = p_x - touch_x, p_y - touch_y
        return Offsets(
            along_m=rel_x * n_x + rel_y * n_y,
            lateral_m=rel_x * t_x + rel_y * t_y,
            yaw_err_rad=math.remainder(self.yaw_rad - yaw_rad, 2 * math.pi),
            to_pre_m=math.hypot(p_x - pre_x, p_y - pre_y),
        )


@dataclass(frozen=True, slots=True)
class Offsets:
    """A base's place relative to its :class:`ContactTarget` (m, rad): computed once per tick, used by the
    machine and by the kind's commands."""

    along_m: float
    """along the normal from ``touching``: < 0 when short of the face"""
    lateral_m: float
    """along the face from ``touching``"""
    yaw_err_rad: float
    """the target's heading minus the base's, wrapped"""
    to_pre_m: float
    """the distance to ``pre``"""


@functools.lru_cache(maxsize=64)
def _face_tangent(footprint: tuple[float, ...], name: str) -> tuple[float, float]:
    """The tangent t (x, y) of the footprint's face ``name``, object frame."""
    t_x, t_y = face(footprint, name).tangent.tolist()
    return t_x, t_y


def contact_target(
    footprint: tuple[float, ...],
    allocation: RobotAllocation,
    object_pose: np.ndarray,
    object_vel: np.ndarray,
    reach_m: float,
    standoff_m: float,
) -> ContactTarget:
    """The target of ``allocation`` on the object at ``object_pose``/``object_vel`` (3,) (x, y, yaw of p),
    for a plate ``reach_m`` ahead of the base.

    With R = R(yaw) the object's rotation: n = R n_b, t = R t_b, c = p + R c_b, the contact point's velocity
    v_p + omega (-r_y, r_x) with r = R c_b, touching = c - reach n, pre = touching - standoff n. In plain
    floats (2-vectors: cheaper than numpy calls).
    """
    x, y, yaw = map(float, object_pose[:3])
    v_x, v_y, omega = map(float, object_vel[:3])
    c, s = math.cos(yaw), math.sin(yaw)
    nb_x, nb_y = allocation.direction_body
    tb_x, tb_y = _face_tangent(tuple(footprint), allocation.face)
    cb_x, cb_y = allocation.contact_point_body
    n_x, n_y = c * nb_x - s * nb_y, s * nb_x + c * nb_y
    r_x, r_y = c * cb_x - s * cb_y, s * cb_x + c * cb_y
    touch_x, touch_y = x + r_x - reach_m * n_x, y + r_y - reach_m * n_y
    return ContactTarget(
        normal=np.array((n_x, n_y)),
        tangent=np.array((c * tb_x - s * tb_y, s * tb_x + c * tb_y)),
        contact_point=np.array((x + r_x, y + r_y)),
        contact_velocity=np.array((v_x - omega * r_y, v_y + omega * r_x)),
        yaw_rad=math.atan2(n_y, n_x),
        touching=np.array((touch_x, touch_y)),
        pre=np.array((touch_x - standoff_m * n_x, touch_y - standoff_m * n_y)),
    )


APPROACH_LANE_M = 0.6
"""how far behind ``pre`` along the normal a robot coming from the side lines up first: about a robot's
length, so that it never cuts across the robots already at the face"""
FROM_THE_SIDE_M = 0.5
"""a base this far to the side of its contact point comes from the side: it lines up behind it first"""
LINED_UP_M = 0.05
"""a base lining up is in its lane once this close to it sideways"""


def approach_aim(target: ContactTarget, offsets: Offsets, lining_up: bool) -> tuple[np.ndarray, bool]:
    """Where an approaching base heads (2,), world frame, and whether it is lining up.

    A base that comes from the side (more than ``FROM_THE_SIDE_M``) lines up first at its lane's entry,
    ``APPROACH_LANE_M`` behind ``pre``, until it is in its lane (``LINED_UP_M``); then it heads for ``pre``.
    A robot joining a team at work (one started by hand, anywhere) thus comes in from behind, between its
    neighbours, rather than through them. ``lining_up``: the last tick's.
    """
    side_m = abs(offsets.lateral_m)
    if (lining_up or side_m > FROM_THE_SIDE_M) and side_m > LINED_UP_M:
        return target.pre - APPROACH_LANE_M * target.normal, True
    return target.pre, False


AIM_AHEAD_M = 0.05
"""a walker heads for the first point of its route farther than this: the corner it has reached is passed"""


@dataclass(frozen=True, slots=True)
class Detour:
    """Where a base walking around the object heads now."""

    aim: np.ndarray
    """(2,) world frame, m"""
    near: bool
    """it is still within the ring, next to the object and the robots at it: it keeps its heading (a turn
    would sweep its plate across them) and only steps out"""


def detour_aim(
    target: ContactTarget,
    offsets: Offsets,
    footprint: tuple[float, ...],
    object_pose: np.ndarray,
    position: np.ndarray,
    margin_m: float,
    obstacles: Sequence[np.ndarray] = (),
) -> Detour | None:
    """Where a base that cannot go straight to its lane heads instead; None when it can.

    A base in its lane (at most ``FROM_THE_SIDE_M`` to the side of its contact point, and short of the face)
    goes straight, unless that way enters the margin of an obstacle it is not within already. Any other goes
    to where its lane meets the ring, the footprint inflated by ``margin_m``
    (``robot_agent.route.ring_margin_m``); if the straight way there enters the ring or one of ``obstacles``
    (world polygons (k, 2), grown by ``robot_agent.route.obstacle_margin_m``), it heads for the next point of
    the shortest route around them.
    From the ring it goes in along its lane: the ring is clear of the robots at the faces, and a lane's entry
    farther out would stand in the way of the robots walking round.
    """
    in_lane = abs(offsets.lateral_m) <= FROM_THE_SIDE_M and offsets.along_m <= 0.0
    if in_lane and not obstacles:
        return None
    x, y, yaw = (float(v) for v in object_pose[:3])
    c, s = math.cos(yaw), math.sin(yaw)

    def to_body(point: np.ndarray) -> tuple[float, float]:
        dx, dy = float(point[0]) - x, float(point[1]) - y
        return (c * dx + s * dy, -s * dx + c * dy)

    here = to_body(position)
    entry = to_body(target.contact_point - margin_m * target.normal)
    rect = inflate(footprint, margin_m)
    polygons = tuple(tuple(to_body(corner) for corner in polygon) for polygon in obstacles)
    pre = to_body(target.pre)
    if in_lane and not any(enters(here, pre, p) for p in polygons if not within(here, p)):
        return None  # straight in along its lane, into no obstacle's margin it is not in already
    if not blocked(here, entry, rect, polygons):
        return None
    path = route(here, entry, rect, polygons)
    aim = next((p for p in path if math.dist(p, here) > AIM_AHEAD_M), path[-1])
    return Detour(np.array((x + c * aim[0] - s * aim[1], y + s * aim[0] + c * aim[1])), inside(here, rect))


@dataclass(slots=True)
class FaceFollower:
    """Which face the robot's allocations name, and whether the contact it feels is on it.

    When the face changes, the robot is still against the old one: its contact is not believed until it has
    been lost once, so that the machine does not go on pushing where the coordinator no longer wants it.
    """

    face: str | None = None
    leaving: bool = False

    def update(self, allocated_face: str, in_contact: bool) -> tuple[bool, bool]:
        """(whether the face changed at this tick, the contact to believe)."""
        changed = self.face is not None and allocated_face != self.face
        self.face = allocated_face
        if changed:
            self.leaving = True
        if self.leaving and not in_contact:
            self.leaving = False
        return changed, in_contact and not self.leaving


def next_mode(
    mode: AgentMode, offsets: Offsets, in_contact: bool, no_contact_s: float, limits: ModeLimits
) -> AgentMode:
    """The mode after this tick (module docstring), from the base's ``offsets`` to its target."""
    yaw_err = offsets.yaw_err_rad
    if mode in (AgentMode.IDLE, AgentMode.APPROACH):
        far = offsets.to_pre_m > limits.arrive_tol_m or abs(yaw_err) > limits.arrive_tol_rad
        mode = AgentMode.APPROACH if far and not in_contact else AgentMode.ENGAGE
    if mode == AgentMode.ENGAGE and in_contact:
        mode = AgentMode.PUSH
    if mode == AgentMode.PUSH and no_contact_s > limits.lost_after_s:
        mode = AgentMode.ENGAGE
    astray = (
        abs(offsets.lateral_m) > limits.reapproach_dist_m
        or offsets.along_m < -2 * limits.standoff_m
        or abs(yaw_err) > REENGAGE_YAW_RAD
    )
    if mode == AgentMode.ENGAGE and astray:
        mode = AgentMode.APPROACH
    return mode
