"""Where along its face each robot may put its contact point: the slots the allocation QP keeps robots in.

Robots sharing a face get disjoint intervals, split halfway between their nominal points and a gap apart
(``robot_spacing_m``, or their mean width and ``side_clearance_m`` when that is more), so the QP can never
ask two robots to pass through each other; every slot stays ``edge_margin_m`` in from the face's ends. The
scenario checks (``quadteam/team/feasibility.py``) judge a team with the same rule and defaults.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import NamedTuple

from protocol.geometry import face

EDGE_MARGIN_M = 0.1
"""contact points stay this far from the ends of a face"""
ROBOT_SPACING_M = 0.2
"""contact points of two robots on one face stay at least this far apart"""
SIDE_CLEARANCE_M = 0.02
"""room left between the bodies of two robots side by side on a face"""


class Seat(NamedTuple):
    """A robot as the slot rule sees it."""

    robot_id: str
    face: str
    nominal_offset_m: float
    """its contact point's place along the face, from the face's centre, m"""
    width_m: float
    """across its push direction, m (0: unknown; then ``robot_spacing_m`` alone keeps others away)"""


def slots(
    footprint_about_p: tuple[float, ...],
    seats: Iterable[Seat],
    edge_margin_m: float = EDGE_MARGIN_M,
    robot_spacing_m: float = ROBOT_SPACING_M,
    side_clearance_m: float = SIDE_CLEARANCE_M,
) -> dict[str, tuple[float, float]]:
    """Each robot's interval (lo, hi) of offsets along its face, m; its nominal point always lies in it.

    Neighbours a and b on a face (a below b) split at (d_a + d_b) / 2, each side keeping half the gap
    g = max(robot_spacing_m, (w_a + w_b) / 2 + side_clearance_m) from the split.
    """

    def gap(a: Seat, b: Seat) -> float:
        return max(robot_spacing_m, 0.5 * (a.width_m + b.width_m) + side_clearance_m)

    seats = list(seats)
    result: dict[str, tuple[float, float]] = {}
    for name in {s.face for s in seats}:
        room = face(footprint_about_p, name).half_length_m - edge_margin_m
        on_face = sorted((s for s in seats if s.face == name), key=lambda s: (s.nominal_offset_m, s.robot_id))
        for i, s in enumerate(on_face):
            lo, hi = -room, room
            if i > 0:
                below = on_face[i - 1]
                lo = max(lo, 0.5 * (below.nominal_offset_m + s.nominal_offset_m) + 0.5 * gap(below, s))
            if i + 1 < len(on_face):
                above = on_face[i + 1]
                hi = min(hi, 0.5 * (s.nominal_offset_m + above.nominal_offset_m) - 0.5 * gap(s, above))
            # the nominal point itself stays allowed, even when robots are closer than the spacing
            result[s.robot_id] = (min(lo, s.nominal_offset_m), max(hi, s.nominal_offset_m))
    return result
