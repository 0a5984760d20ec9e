"""Where a robot that names no place of its own pushes: a face and an offset the coordinator gives it.

An agent started by hand without ``--face`` or ``--scenario`` reports no face (``UNPLACED``); the coordinator
places it once, when it first reports, and the allocations it sends that robot carry the face and contact
point, which the agent's behaviour follows. Pure: no messages, no clocks.

The face: the one whose inward normal points most along the way the object is to go (the desired velocity,
else the desired position's offset from where the object is, in the object frame); among faces that point
the same way, the one with room. The offset: on that face, the point farthest from the robots already
there, at least a gap (``Planner._slots``' spacing) from each, and, for a face nobody pushes on, its centre.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from protocol.geometry import face
from protocol.schema import FACES

GRID_M = 0.01
"""the offsets tried along a face, m apart"""


@dataclass(frozen=True, slots=True)
class Place:
    """A robot's face and nominal offset along it (m from the face centre)."""

    face: str
    offset_m: float


def offset_on_face(
    footprint: tuple[float, ...],
    name: str,
    taken: Sequence[tuple[Place, float]],
    width_m: float,
    spacing_m: float,
    clearance_m: float,
    edge_margin_m: float,
) -> tuple[float, float]:
    """(margin m, offset m) of the best spot for a robot ``width_m`` wide on face ``name``, beside ``taken``
    ((place, width m) of the robots already placed, on any face): the point farthest from the robots on that
    face beyond the gap each needs (its margin; >= 0: it fits), the centre winning ties; a free face's
    centre, with an infinite margin."""
    room = max(0.0, face(footprint, name).half_length_m - edge_margin_m)
    others = [(p.offset_m, w) for p, w in taken if p.face == name]
    if not others:
        return math.inf, 0.0
    candidates = np.arange(-room, room + 1e-9, GRID_M) if room > 0 else np.zeros(1)
    # the margin to the nearest neighbour beyond the gap it needs; the centre wins ties
    margins = np.min([np.abs(candidates - d) - max(spacing_m, 0.5 * (width_m + w) + clearance_m)
                      for d, w in others], axis=0)  # fmt: skip
    i = int(np.lexsort((np.abs(candidates), -np.round(margins, 9)))[0])
    return float(margins[i]), float(np.round(candidates[i], 6))


def place_robot(
    footprint: tuple[float, ...],
    heading_body: np.ndarray,
    taken: Sequence[tuple[Place, float]],
    width_m: float,
    spacing_m: float,
    clearance_m: float,
    edge_margin_m: float,
) -> Place:
    """The place of a robot ``width_m`` wide, the object to go along ``heading_body`` (2,) (object frame; any
    length, zero: +x), beside ``taken`` ((place, width m) of the robots already placed)."""
    heading = np.asarray(heading_body, float)
    norm = float(np.linalg.norm(heading))
    heading = heading / norm if norm > 1e-9 else np.array([1.0, 0.0])
    ranked = sorted(FACES, key=lambda name: -float(face(footprint, name).normal @ heading))
    best: tuple[float, Place] | None = None
    for name in ranked:
        spot = offset_on_face(footprint, name, taken, width_m, spacing_m, clearance_m, edge_margin_m)
        margin, offset = spot
        if margin >= -1e-9:
            return Place(name, offset)
        if best is None:
            best = (margin, Place(name, offset))
    assert best is not None  # FACES is not empty
    return best[1]
