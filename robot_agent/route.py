"""The way around the object to another face: the shortest path clear of it, of the robots at it, and of
the course's obstacles.

A robot sent to a face it cannot reach in a straight line (the coordinator moved it to another face, or it
starts on the far side) walks around the object's footprint inflated by a ring wide enough to pass the robots
pushing at the faces: the ring's margin is the depth of a robot at a face (its length) plus the walker's half
width and a clearance (:func:`ring_margin_m`). Each obstacle is a convex polygon grown by half the walker's
diagonal and the clearance (:func:`obstacle_margin_m`; a cylinder as the octagon around its grown circle). The
shortest path from a point to another among convex polygons runs along straight segments between their
corners, so the route is the shortest path in the visibility graph of the two points, the ring's four
corners and the obstacles' (Dijkstra). A point inside the ring (a robot leaving the face it pushed on) first
steps straight out through the nearest side.

Everything is in the object frame, about p (the footprint's frame): the object moves slowly next to a robot
walking, and the route is planned again at every decision from where the object is then. Pure: no messages.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Sequence

Point = tuple[float, float]
Rect = tuple[float, float, float, float]
"""(x_min, x_max, y_min, y_max), m"""
Polygon = tuple[Point, ...]
"""a convex polygon's corners, counter-clockwise, m"""

CLEARANCE_M = 0.15
"""between the walker's side and a robot at a face, m (one about to engage stands a standoff farther out)"""
_INSIDE_EPS_M = 1e-9
"""a segment along the ring's side, or a point on it, is outside"""


def ring_margin_m(robot_length_m: float, robot_width_m: float) -> float:
    """How far out from the footprint a walker's centre keeps, m: a robot at a face reaches about its length
    out from it (its plate on the face, its body behind), plus the walker's half width and ``CLEARANCE_M``."""
    return robot_length_m + 0.5 * robot_width_m + CLEARANCE_M


def obstacle_margin_m(robot_length_m: float, robot_width_m: float) -> float:
    """How far from an obstacle a walker's centre keeps, m: half its footprint's diagonal plus
    ``CLEARANCE_M``. A walker keeps the heading of the face it goes to, not of its way, so any side of it,
    its plate's corners included, may pass an obstacle."""
    return 0.5 * math.hypot(robot_length_m, robot_width_m) + CLEARANCE_M


def enters(a: Point, b: Point, polygon: Polygon) -> bool:
    """Whether the segment a-b passes through the open interior of the convex ``polygon`` (Cyrus-Beck
    clipping against each side pushed in by a hair, so that a segment along a side does not count)."""
    (ax, ay), (bx, by) = a, b
    dx, dy = bx - ax, by - ay
    t0, t1 = 0.0, 1.0
    for (px, py), (qx, qy) in itertools.pairwise((*polygon, polygon[0])):
        # inward normal of side p-q of a counter-clockwise polygon, and the point's depth along it
        nx, ny = -(qy - py), qx - px
        length = math.hypot(nx, ny)
        depth = ((ax - px) * nx + (ay - py) * ny) / length - _INSIDE_EPS_M
        rate = (dx * nx + dy * ny) / length
        if rate == 0.0:
            if depth <= 0.0:
                return False
            continue
        t = -depth / rate
        if rate > 0.0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 >= t1:
            return False
    return True


def inflate(footprint: Sequence[float], margin_m: float) -> Rect:
    """The footprint (x_min, x_max, y_min, y_max) grown by ``margin_m`` on every side."""
    x0, x1, y0, y1 = footprint
    return (x0 - margin_m, x1 + margin_m, y0 - margin_m, y1 + margin_m)


def inside(point: Point, rect: Rect) -> bool:
    """Whether ``point`` lies in the open interior of ``rect``."""
    x, y = point
    e = _INSIDE_EPS_M
    return rect[0] + e < x < rect[1] - e and rect[2] + e < y < rect[3] - e


def crosses(a: Point, b: Point, rect: Rect) -> bool:
    """Whether the segment a-b passes through the open interior of ``rect`` (Liang-Barsky clipping against
    the rectangle shrunk by a hair, so that a segment along a side does not count)."""
    e = _INSIDE_EPS_M
    lo_x, hi_x, lo_y, hi_y = rect[0] + e, rect[1] - e, rect[2] + e, rect[3] - e
    if lo_x >= hi_x or lo_y >= hi_y:
        return False
    (ax, ay), (bx, by) = a, b
    dx, dy = bx - ax, by - ay
    t0, t1 = 0.0, 1.0
    for p, q in ((-dx, ax - lo_x), (dx, hi_x - ax), (-dy, ay - lo_y), (dy, hi_y - ay)):
        if p == 0.0:
            if q <= 0.0:
                return False  # parallel to this side and outside it (or on it)
            continue
        t = q / p
        if p < 0.0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 >= t1:
            return False
    return True


def step_out(point: Point, rect: Rect, obstacles: Sequence[Polygon] = ()) -> Point:
    """Where a point inside ``rect`` leaves it: straight out through the nearest side whose way out enters
    none of ``obstacles`` (but one that holds ``point`` already), or the nearest side if every way does
    (itself if outside)."""
    if not inside(point, rect):
        return point
    x, y = point
    exits = sorted(((x - rect[0], (rect[0], y)), (rect[1] - x, (rect[1], y)),
                    (y - rect[2], (x, rect[2])), (rect[3] - y, (x, rect[3]))))  # fmt: skip
    ahead = [p for p in obstacles if not within(point, p)]
    clear = (out for _, out in exits if not any(enters(point, out, p) or within(out, p) for p in ahead))
    return next(clear, exits[0][1])


def blocked(a: Point, b: Point, rect: Rect, obstacles: Sequence[Polygon] = ()) -> bool:
    """Whether the segment a-b enters ``rect`` or any of ``obstacles``."""
    return crosses(a, b, rect) or any(enters(a, b, polygon) for polygon in obstacles)


def route(start: Point, goal: Point, rect: Rect, obstacles: Sequence[Polygon] = ()) -> list[Point]:
    """The shortest path from ``start`` to ``goal`` that enters neither ``rect``'s interior nor any of
    ``obstacles``, as the points to head for in turn (``goal`` last; ``start`` not included). (m, object
    frame)

    A start or goal inside ``rect`` is joined to it by a straight step through the nearest side
    (:func:`step_out`): the leg off the face a robot leaves (through the nearest side whose way out enters
    no obstacle's margin), and the lane into the face it goes to. Likewise
    a start or goal inside an obstacle's grown polygon (a robot nearer to it than its margin, a face's lane
    beside it) is joined to the nearest point of that polygon's boundary outside the ring, so that the
    walker comes about no nearer to the obstacle than the point it starts from or goes to; an obstacle
    whose margin holds both is left out. Corners inside the ring or an obstacle are no way through; where
    the obstacles leave no way at all, the route is the one around the ring alone. An obstacle that cannot
    be left so (the way out ends in another obstacle) is left out.
    """
    exit_, entry = step_out(start, rect, obstacles), step_out(goal, rect)
    # within the margin of the same obstacle at both ends, the walker is as near to it as it must be
    obstacles = [p for p in obstacles if not (within(exit_, p) and within(entry, p))]
    away, near = _escape(exit_, rect, obstacles), _escape(entry, rect, obstacles)
    begin, end = away or exit_, near or entry
    kept = [p for p in obstacles if not (within(begin, p) or within(end, p))]
    path = _shortest(begin, end, rect, kept)
    if path is None:
        path = _shortest(exit_, entry, rect, []) or [entry]
    else:
        path = [*([begin] if away else []), *path, *([entry] if near else [])]
    return _without_repeats([*([exit_] if exit_ != start else []), *path, goal], start)


def _shortest(begin: Point, end: Point, rect: Rect, obstacles: Sequence[Polygon]) -> list[Point] | None:
    """The shortest path from ``begin`` to ``end``, both outside ``rect`` and ``obstacles``, round their
    corners (Dijkstra on the visibility graph), as the points after ``begin`` (``end`` last); None when
    there is none."""
    corners = [(rect[0], rect[2]), (rect[1], rect[2]), (rect[1], rect[3]), (rect[0], rect[3])]
    if obstacles:
        corners += [c for polygon in obstacles for c in polygon if not inside(c, rect)]
        corners = [c for c in corners if not any(within(c, polygon) for polygon in obstacles)]
    nodes = [begin, *corners, end]
    target = len(nodes) - 1
    best = [math.inf] * len(nodes)
    previous = [-1] * len(nodes)
    best[0] = 0.0
    queue = [(0.0, 0)]
    while queue:
        cost, i = heapq.heappop(queue)
        if cost > best[i]:
            continue
        if i == target:
            break
        for j in range(1, len(nodes)):
            if j != i and not blocked(nodes[i], nodes[j], rect, obstacles):
                c = cost + math.dist(nodes[i], nodes[j])
                if c < best[j] - 1e-12:
                    best[j], previous[j] = c, i
                    heapq.heappush(queue, (c, j))
    if best[target] == math.inf:
        return None
    path: list[Point] = []
    i = target
    while i > 0:
        path.append(nodes[i])
        i = previous[i]
    path.reverse()
    return path


def _escape(point: Point, rect: Rect, obstacles: Sequence[Polygon]) -> Point | None:
    """The nearest point to ``point``, inside one of ``obstacles`` (grown), on that obstacle's boundary and
    outside ``rect`` and the other obstacles: where a walker nearer to the obstacle than its margin leaves
    that margin, or enters it on its way to a point within it. None when ``point`` is in no obstacle, or in
    more than one, or when no point of that boundary is clear."""
    holding = [polygon for polygon in obstacles if within(point, polygon)]
    if len(holding) != 1:
        return None
    polygon = holding[0]
    clear = [c for c in _boundary_candidates(point, polygon, rect)
             if not inside(c, rect) and not any(within(c, other) for other in obstacles)]  # fmt: skip
    return min(clear, key=lambda c: math.dist(c, point), default=None)


def _boundary_candidates(point: Point, polygon: Polygon, rect: Rect) -> list[Point]:
    """Points of the convex ``polygon``'s boundary among which the nearest one to ``point`` outside
    ``rect`` lies: the foot of the perpendicular from ``point`` on each side, the corners, and where the
    sides cross the lines of ``rect``'s sides."""
    x, y = point
    found: list[Point] = list(polygon)
    for (px, py), (qx, qy) in itertools.pairwise((*polygon, polygon[0])):
        dx, dy = qx - px, qy - py
        length2 = dx * dx + dy * dy
        t = min(max(((x - px) * dx + (y - py) * dy) / length2, 0.0), 1.0)
        found.append((px + t * dx, py + t * dy))
        for axis, value in ((0, rect[0]), (0, rect[1]), (1, rect[2]), (1, rect[3])):
            d = dx if axis == 0 else dy
            if d != 0.0 and 0.0 < (t := (value - (px if axis == 0 else py)) / d) < 1.0:
                found.append((px + t * dx, py + t * dy))
    return found


def within(point: Point, polygon: Polygon) -> bool:
    """Whether ``point`` lies in the open interior of the convex ``polygon`` (counter-clockwise)."""
    x, y = point
    return all((qx - px) * (y - py) - (qy - py) * (x - px) > _INSIDE_EPS_M
               for (px, py), (qx, qy) in itertools.pairwise((*polygon, polygon[0])))  # fmt: skip


def _without_repeats(path: list[Point], start: Point) -> list[Point]:
    """``path`` without points that repeat the one before them (or ``start``)."""
    kept: list[Point] = []
    last = start
    for point in path:
        if math.dist(point, last) > 1e-12:
            kept.append(point)
            last = point
    return kept


def path_length_m(start: Point, path: Sequence[Point]) -> float:
    """The length of the polyline ``start``, ``path``..., m."""
    points = [start, *path]
    return sum(math.dist(a, b) for a, b in itertools.pairwise(points))
