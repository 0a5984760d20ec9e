"""The course: static obstacles as the map every process knows, and whether a planar outline clears them.

An obstacle is a world box (centre, full extents, yaw) or an upright cylinder (centre, radius), fixed to the
ground; the simulator adds it as a fixed body and reports every contact with it. The object's outline is its
footprint: the main box and each part's box, rectangles in the object's frame about p. Overlap of two
rectangles is the separating-axis test over their four edge normals; of a rectangle and a circle, whether the
circle's centre lies within its radius of the rectangle. ``clearance_m`` grows every obstacle by that much
(the room a check asks for); 0 asks only that the shapes do not overlap (touching edges do not count).

Vectorised over poses: ``poses`` (n, 3) rows of (x, y, yaw) of p in the world, m and rad.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from protocol.errors import ScenarioError

Rect = tuple[float, float, float, float]
"""(x_min, x_max, y_min, y_max) in a body frame, m"""


class ObstacleShape(StrEnum):
    BOX = "box"
    CYLINDER = "cylinder"


MAX_OBSTACLE_SIZE_M = 100.0
_SIDES = 8
"""a cylinder as a polygon (:meth:`Obstacle.polygon`): the octagon around it"""
OBSTACLE_HEIGHT_M = 0.8
"""how tall every obstacle stands: above any object a team pushes and an A1's body, so nothing rides over
one"""


def _finite(field: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(field, f"expected a finite number, got {value!r}")
    return float(value)


def _extent(field: str, value: object) -> float:
    number = _finite(field, value)
    if not 0 < number <= MAX_OBSTACLE_SIZE_M:
        raise ScenarioError(field, f"must be in (0, {MAX_OBSTACLE_SIZE_M:g}] m, got {value!r}")
    return number


def _pair(field: str, value: object) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ScenarioError(field, f"expected 2 numbers, got {value!r}")
    return _finite(f"{field}[0]", value[0]), _finite(f"{field}[1]", value[1])


@dataclass(frozen=True, slots=True)
class Obstacle:
    """A static obstacle of the course (a scenario's ``[[obstacle]]``), fixed to the ground.

    ``shape``: box or cylinder. ``center``: (x, y) world, m. A box has ``size``, its full (x, y) extents, m,
    each in (0, 100], turned by ``yaw_rad``; a cylinder has ``radius_m`` in (0, 100] and no size or yaw.
    """

    shape: ObstacleShape
    center: tuple[float, float]
    size: tuple[float, float] | None = None
    radius_m: float | None = None
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        if self.shape not in tuple(ObstacleShape):
            raise ScenarioError("shape", f"expected one of {', '.join(ObstacleShape)}, got {self.shape!r}")
        object.__setattr__(self, "shape", ObstacleShape(self.shape))
        object.__setattr__(self, "center", _pair("center", self.center))
        object.__setattr__(self, "yaw_rad", _finite("yaw", self.yaw_rad))
        if self.shape == ObstacleShape.BOX:
            if self.size is None:
                raise ScenarioError("size", "a box needs its size = [x, y] (m)")
            if self.radius_m is not None:
                raise ScenarioError("radius", "a box has a size, not a radius")
            x, y = _pair("size", self.size)
            object.__setattr__(self, "size", (_extent("size[0]", x), _extent("size[1]", y)))
        else:
            if self.radius_m is None:
                raise ScenarioError("radius", "a cylinder needs its radius (m)")
            if self.size is not None:
                raise ScenarioError("size", "a cylinder has a radius, not a size")
            if self.yaw_rad != 0.0:
                raise ScenarioError("yaw", "only a box has a yaw")
            object.__setattr__(self, "radius_m", _extent("radius", self.radius_m))

    def describe(self) -> str:
        """One line for an error or an event: ``box 0.6 x 1.2 m at (2, 0.8)``."""
        at = f"at ({self.center[0]:g}, {self.center[1]:g})"
        if self.shape == ObstacleShape.CYLINDER:
            return f"cylinder of radius {self.radius_m:g} m {at}"
        assert self.size is not None  # checked at construction
        return f"box {self.size[0]:g} x {self.size[1]:g} m {at}"

    def corners(self, grown_by_m: float = 0.0) -> np.ndarray:
        """A box's corners in the world, counter-clockwise (4, 2), its sides pushed out by ``grown_by_m``."""
        half_x, half_y = (h + grown_by_m for h in self.half_extents())
        pose = np.array([[self.center[0], self.center[1], self.yaw_rad]])
        return _corners(pose, (-half_x, half_x, -half_y, half_y))[0]

    def polygon(self, grown_by_m: float = 0.0) -> np.ndarray:
        """The obstacle grown by ``grown_by_m`` as a convex polygon that holds it, world, counter-clockwise
        (k, 2): a box's corners, or the octagon around a cylinder's circle."""
        if self.shape == ObstacleShape.BOX:
            return self.corners(grown_by_m)
        radius = (self.half_extents()[0] + grown_by_m) / math.cos(math.pi / _SIDES)
        angles = (np.arange(_SIDES) + 0.5) * (2 * math.pi / _SIDES)
        return np.asarray(self.center) + radius * np.stack([np.cos(angles), np.sin(angles)], -1)

    def geometry(self) -> tuple[float, float, float, float, float]:
        """(centre x, centre y, half extent x, half extent y, yaw), m and rad: how a message carries it
        (:meth:`from_geometry`)."""
        return (*self.center, *self.half_extents(), self.yaw_rad)

    @classmethod
    def from_geometry(cls, shape: ObstacleShape, geometry: Sequence[float]) -> Obstacle:
        """The obstacle a message's :meth:`geometry` describes."""
        x, y, half_x, half_y, yaw = (float(v) for v in geometry)
        if ObstacleShape(shape) == ObstacleShape.CYLINDER:
            return cls(ObstacleShape.CYLINDER, (x, y), radius_m=half_x)
        return cls(ObstacleShape.BOX, (x, y), size=(2 * half_x, 2 * half_y), yaw_rad=yaw)

    def half_extents(self) -> tuple[float, float]:
        """Half the box's (x, y) size, or the cylinder's radius twice, m."""
        if self.shape == ObstacleShape.CYLINDER:
            assert self.radius_m is not None
            return self.radius_m, self.radius_m
        assert self.size is not None
        return self.size[0] / 2, self.size[1] / 2


def _corners(poses: np.ndarray, rect: Rect) -> np.ndarray:
    """The world corners (n, 4, 2) of ``rect`` (body frame about p) at each pose (n, 3)."""
    x0, x1, y0, y1 = rect
    local = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (n, 2, 2)
    return poses[:, None, :2] + np.einsum("nij,kj->nki", rot, local)


def _separated(a: np.ndarray, b: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Whether the convex polygons a (n, k, 2) and b (n, m, 2) have a gap along any of ``axes`` (n, j, 2):
    (n,)."""
    pa = np.einsum("nkd,njd->njk", a, axes)
    pb = np.einsum("nkd,njd->njk", b, axes)
    return np.any((pa.max(-1) <= pb.min(-1)) | (pb.max(-1) <= pa.min(-1)), axis=-1)


def _box_hits(corners: np.ndarray, obstacle: Obstacle, clearance_m: float) -> np.ndarray:
    """Whether rectangles with ``corners`` (n, 4, 2) overlap the box ``obstacle`` grown by ``clearance_m``
    (its edges pushed out, its corners kept square: a bound a little past the rounded one). (n,)"""
    box = np.broadcast_to(obstacle.corners(clearance_m), corners.shape)
    edges = np.concatenate([corners[:, 1:3] - corners[:, 0:2], box[:, 1:3] - box[:, 0:2]], axis=1)
    axes = np.stack([-edges[..., 1], edges[..., 0]], -1)  # the edges' normals (n, 4, 2)
    return ~_separated(corners, box, axes)


def _circle_hits(corners: np.ndarray, obstacle: Obstacle, clearance_m: float) -> np.ndarray:
    """Whether rectangles with ``corners`` (n, 4, 2) come within ``radius + clearance_m`` of the cylinder's
    axis (strictly). (n,)"""
    centre = np.asarray(obstacle.center, float)
    origin, ex, ey = corners[:, 0], corners[:, 1] - corners[:, 0], corners[:, 3] - corners[:, 0]
    rel = centre - origin
    u = np.clip(np.einsum("nd,nd->n", rel, ex) / np.einsum("nd,nd->n", ex, ex), 0.0, 1.0)
    v = np.clip(np.einsum("nd,nd->n", rel, ey) / np.einsum("nd,nd->n", ey, ey), 0.0, 1.0)
    nearest = origin + u[:, None] * ex + v[:, None] * ey
    return np.hypot(*(nearest - centre).T) < obstacle.half_extents()[0] + clearance_m


def outline_hits(
    poses: np.ndarray, outline: Sequence[Rect], obstacle: Obstacle, clearance_m: float = 0.0
) -> np.ndarray:
    """Whether the outline (rectangles, body frame about p) at each of ``poses`` (n, 3) overlaps
    ``obstacle`` grown by ``clearance_m`` (m). (n,) bool"""
    poses = np.atleast_2d(np.asarray(poses, float))
    hits = np.zeros(len(poses), bool)
    for rect in outline:
        corners = _corners(poses, rect)
        if obstacle.shape == ObstacleShape.CYLINDER:
            hits |= _circle_hits(corners, obstacle, clearance_m)
        else:
            hits |= _box_hits(corners, obstacle, clearance_m)
    return hits


SAMPLE_STEP_M = 0.02
"""the largest step of any point of the object's outline between two poses a path is checked at, m"""


def first_hit(
    times_s: np.ndarray, poses: np.ndarray, outline: Sequence[Rect], obstacles: Sequence[Obstacle]
) -> tuple[int, float] | None:
    """The first obstacle (its index) the outline meets along a path sampled at ``times_s`` (n,) as
    ``poses`` (n, 3), and when (s); None when it clears them all. Sample the path finely enough that no
    point of the outline moves more than ``SAMPLE_STEP_M`` between two samples."""
    best: tuple[int, float] | None = None
    for i, obstacle in enumerate(obstacles):
        hits = np.flatnonzero(outline_hits(poses, outline, obstacle))
        if len(hits) and (best is None or times_s[hits[0]] < best[1]):
            best = (i, float(times_s[hits[0]]))
    return best
