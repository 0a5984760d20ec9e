"""The object's outline as the team sees it: faces of its footprint, in the object frame about p.

Face conventions: ``n`` is the unit normal pointing into the object (the direction a robot on that face
pushes), ``t = (-n_y, n_x)`` the face tangent along which the contact offset d is measured.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from protocol.errors import FieldError
from protocol.schema import FACES


@dataclass(frozen=True, slots=True)
class Face:
    """One face of the footprint: centre r_0 (2,), inward normal n (2,), tangent t (2,), half length (m)."""

    name: str
    centre: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray
    half_length_m: float

    def point(self, offset_m: float) -> np.ndarray:
        """r_i = r_0 + d t_i: the point at ``offset_m`` along the face, object frame about p. (2,)"""
        return self.centre + offset_m * self.tangent


def face(footprint_about_p: tuple[float, ...], name: str) -> Face:
    """The face ``name`` ("-x", "+x", "-y", "+y") of the footprint (x_min, x_max, y_min, y_max)."""
    if name not in FACES:
        raise FieldError("face", f"must be one of {list(FACES)}, got {name!r}")
    x0, x1, y0, y1 = footprint_about_p
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    centre, normal, half = {
        "-x": ((x0, cy), (1.0, 0.0), 0.5 * (y1 - y0)),
        "+x": ((x1, cy), (-1.0, 0.0), 0.5 * (y1 - y0)),
        "-y": ((cx, y0), (0.0, 1.0), 0.5 * (x1 - x0)),
        "+y": ((cx, y1), (0.0, -1.0), 0.5 * (x1 - x0)),
    }[name]
    n = np.array(normal)
    return Face(name, np.array(centre), n, np.array([-n[1], n[0]]), half)


def faces_toward(footprint_about_p: tuple[float, ...], direction: np.ndarray) -> tuple[str, ...]:
    """The footprint's faces, those whose inward normal (a push from them) points most along ``direction``
    (2,: object frame, any length) first; ties in ``FACES`` order."""
    way = np.asarray(direction, float)[:2]
    return tuple(sorted(FACES, key=lambda name: -float(face(footprint_about_p, name).normal @ way)))


def rotation(yaw: float) -> np.ndarray:
    """R(yaw), planar rotation from the object frame to the world. (2, 2)"""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def to_world(pose: tuple[float, ...] | np.ndarray, point_body: np.ndarray) -> np.ndarray:
    """World position of a point given in the object frame about p; the object is at ``pose`` (x, y, yaw)."""
    return np.asarray(pose[:2]) + rotation(pose[2]) @ point_body
