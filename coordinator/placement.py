"""Where a robot that names no place of its own pushes: a face and an offset the coordinator gives it.

An agent started by hand without ``--face``, or for a scenario robot that names none, reports no face
(``UNPLACED``); the coordinator places it once, when it first reports, and the allocations it sends that
robot carry the face and contact point, which the agent's behaviour follows. Pure: no messages, no clocks.

The face: the one whose inward normal points most along the way the object is to go (:func:`way_to_go`, in
the object frame); among faces that point the same way, the one with room. The offset: on that face, among
the points at least a gap (``Planner._slots``' spacing) from every robot already there, the one nearest the
robot's own place along the face (robots placed together do not cross each other's way in); for a robot
whose place is not known, the point farthest from the others, and for a face nobody pushes on, its centre.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from protocol.geometry import face, faces_toward
from protocol.trajectory import Trajectory

START_LOOK_S = 1.0
"""before the path moves, the way to go is where its first this many seconds of motion lead"""
GRID_M = 0.01
"""the offsets tried along a face, m apart"""


def way_to_go(trajectory: Trajectory, sim_time_s: float, q: np.ndarray) -> np.ndarray:
    """(2,) world, any length: the way the object at ``q`` (3,) is to go at ``sim_time_s``. While the path
    moves, its desired velocity; before it starts, where its first ``START_LOOK_S`` of motion lead (a team
    placed while the path waits is placed for the motion to come); after it ends, or where it never moves,
    toward the desired position (zero there)."""
    desired = trajectory.sample(sim_time_s)
    if float(np.linalg.norm(desired.qd[:2])) > 1e-6:
        return np.asarray(desired.qd[:2], float)
    if sim_time_s < trajectory.start_s:
        start = trajectory.sample(trajectory.start_s).q[:2]
        ahead = trajectory.sample(min(trajectory.end_s, trajectory.start_s + START_LOOK_S)).q[:2] - start
        if float(np.linalg.norm(ahead)) > 1e-9:
            return np.asarray(ahead, float)
    return np.nan_to_num(np.asarray(desired.q[:2] - q[:2], float))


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
    position_body: np.ndarray | None = None,
) -> tuple[float, float]:
    """(margin m, offset m) of the best spot for a robot ``width_m`` wide on face ``name``, beside ``taken``
    ((place, width m) of the robots already placed, on any face), the margin being how far the spot is
    beyond the gap its nearest neighbour needs (>= 0: it fits; infinite on a free face). With
    ``position_body`` (2,: where the robot is, object frame), the fitting spot nearest its projection on the
    face; without (or if none fits), the point farthest from the robots on that face, the centre winning
    ties, and a free face's centre."""
    f = face(footprint, name)
    room = max(0.0, f.half_length_m - edge_margin_m)
    others = [(p.offset_m, w) for p, w in taken if p.face == name]
    candidates = np.arange(-room, room + 1e-9, GRID_M) if room > 0 else np.zeros(1)
    if others:
        gaps = [np.abs(candidates - d) - max(spacing_m, 0.5 * (width_m + w) + clearance_m) for d, w in others]
        margins = np.min(gaps, axis=0)
    else:
        margins = np.full(len(candidates), math.inf)
    fits = margins >= -1e-9
    if position_body is not None and fits.any():
        along = float((np.asarray(position_body, float) - f.centre) @ f.tangent)
        i = int(np.argmin(np.where(fits, np.abs(candidates - along), math.inf)))
        return float(margins[i]), float(np.round(candidates[i], 6))
    if not others:
        return math.inf, 0.0
    i = int(np.lexsort((np.abs(candidates), -np.round(margins, 9)))[0])  # the centre wins ties
    return float(margins[i]), float(np.round(candidates[i], 6))


def place_robot(
    footprint: tuple[float, ...],
    heading_body: np.ndarray,
    taken: Sequence[tuple[Place, float]],
    width_m: float,
    spacing_m: float,
    clearance_m: float,
    edge_margin_m: float,
    position_body: np.ndarray | None = None,
) -> Place:
    """The place of a robot ``width_m`` wide, the object to go along ``heading_body`` (2,) (object frame; any
    length, zero: +x), beside ``taken`` ((place, width m) of the robots already placed); the robot is at
    ``position_body`` (2,, object frame) if known."""
    heading = np.asarray(heading_body, float)
    norm = float(np.linalg.norm(heading))
    heading = heading / norm if norm > 1e-9 else np.array([1.0, 0.0])
    ranked = faces_toward(footprint, heading)
    best: tuple[float, Place] | None = None
    for name in ranked:
        margin, offset = offset_on_face(
            footprint, name, taken, width_m, spacing_m, clearance_m, edge_margin_m, position_body
        )
        if margin >= -1e-9:
            return Place(name, offset)
        if best is None:
            best = (margin, Place(name, offset))
    assert best is not None  # FACES is not empty
    return best[1]
