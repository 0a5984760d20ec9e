"""Where a robot that names no place of its own pushes: a face and an offset the coordinator gives it.

An agent started by hand without ``--face``, or for a scenario robot that names none, reports no face
(``UNPLACED``); the coordinator places it once, when it first reports, and the allocations it sends that
robot carry the face and contact point, which the agent's behaviour follows. Pure: no messages, no clocks.

The face: the one that makes the team strongest over the rest of the path. The object's mass and friction
are unknown, but the directions its footprint's sliding asks for along the path are not
(``coordinator.demand``); the team's strength is the largest sliding force, mu m g, it could push along
the whole path within the robots' limits (:func:`team_strength`, an LP). A path that heads 1 rad off the
object's axis needs pushes from behind and from the side at once: robots placed by the way the object goes
now would all go behind, and the box would slide off sideways. Faces that serve alike are ranked by the way
the object is to go now (``Trajectory.way_to_go``); while no face yet makes the team strong (its first
robot, on a path no single face can push along), the one that leaves the least of the path's directions
out.

The offset: on each face, the spots at least a gap (``Planner._slots``' spacing) from every robot already
there are its best one (:func:`offset_on_face`: nearest the robot's own place along the face, or, where that
is not known, farthest from the others) and the face's centre and ends; the strength decides among them,
the best spot first. Robots placed together (:func:`place_team`) are then handed the places that make them
walk least, so that their ways in do not cross.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from coordinator.demand import half_diagonal_m
from coordinator.slots import Seat, slots
from protocol.geometry import face, faces_toward

GRID_M = 0.01
"""the offsets tried along a face, m apart"""
TIE_SHARE = 0.02
"""faces whose teams are this close (a share of the best) serve the path alike: the heading decides"""
HAND_OUT_MAX = 6
"""up to this many robots placed together are handed their places by trying every order"""
LEFT_OUT_SHARE = 0.05
"""a team is strong enough for a path that it pushes all but this share of (the tracking makes up a small
push across the object by turning it a little)"""
STRONG_N = 1e-6
"""a team below this strength (N of mu m g) cannot push along the whole path"""


@dataclass(frozen=True, slots=True)
class Place:
    """A robot's face and nominal offset along it (m from the face centre)."""

    face: str
    offset_m: float


@dataclass(frozen=True, slots=True)
class Spacing:
    """How robots share a face (``coordinator.slots``), for placing one among them."""

    spacing_m: float
    clearance_m: float
    edge_margin_m: float


@dataclass(frozen=True, slots=True)
class Placed:
    """A robot of the team as placement sees it: where it pushes, how wide it is (m) and how hard it can
    push (N)."""

    place: Place
    width_m: float
    limit_n: float


@dataclass(frozen=True, slots=True)
class Newcomer:
    """A robot to be placed: how wide it is (m), how hard it can push (N), and where it is (2,, object
    frame; None if not known)."""

    width_m: float
    limit_n: float
    position_body: np.ndarray | None = None


def _spots(
    footprint: tuple[float, ...],
    name: str,
    taken: Sequence[tuple[Place, float]],
    width_m: float,
    spacing: Spacing,
) -> tuple[np.ndarray, np.ndarray]:
    """The offsets tried on face ``name`` (``GRID_M`` apart, ``edge_margin_m`` in from its ends), and each
    one's margin: how far it is beyond the gap its nearest neighbour of ``taken`` needs (>= 0: it fits;
    infinite on a free face). ((k,), (k,))"""
    f = face(footprint, name)
    room = max(0.0, f.half_length_m - spacing.edge_margin_m)
    others = [(p.offset_m, w) for p, w in taken if p.face == name]
    candidates = np.round(np.arange(-room, room + 1e-9, GRID_M), 6) if room > 0 else np.zeros(1)
    if not others:
        return candidates, np.full(len(candidates), math.inf)
    gaps = [np.abs(candidates - d) - max(spacing.spacing_m, 0.5 * (width_m + w) + spacing.clearance_m)
            for d, w in others]  # fmt: skip
    return candidates, np.min(gaps, axis=0)


def offset_on_face(
    footprint: tuple[float, ...],
    name: str,
    taken: Sequence[tuple[Place, float]],
    width_m: float,
    spacing: Spacing,
    position_body: np.ndarray | None = None,
) -> tuple[float, float]:
    """(margin m, offset m) of the best spot for a robot ``width_m`` wide on face ``name``, beside ``taken``
    ((place, width m) of the robots already placed, on any face; margin: :func:`_spots`). With
    ``position_body`` (2,: where the robot is, object frame), the fitting spot nearest its projection on the
    face; without (or if none fits), the point farthest from the robots on that face, the centre winning
    ties, and a free face's centre."""
    candidates, margins = _spots(footprint, name, taken, width_m, spacing)
    fits = margins >= -1e-9
    if position_body is not None and fits.any():
        i = int(
            np.argmin(np.where(fits, np.abs(candidates - _along(footprint, name, position_body)), math.inf))
        )
        return float(margins[i]), float(candidates[i])
    if np.isinf(margins).all():  # a free face
        return math.inf, 0.0
    i = int(np.lexsort((np.abs(candidates), -np.round(margins, 9)))[0])  # the centre wins ties
    return float(margins[i]), float(candidates[i])


def side_by_side(
    footprint: tuple[float, ...], name: str, widths_m: Sequence[float], spacing: Spacing
) -> list[float] | None:
    """The offsets (m, ascending) of robots ``widths_m`` wide (in that order) on face ``name`` with nobody
    else on it: side by side, each pair the gap apart that :func:`_spots` asks, the row centred on the face;
    None when the row is longer than the face's room (``edge_margin_m`` in from its ends). A robot placed
    alone at a free face's centre may leave no room for a second that would fit beside it (two A1s, 0.3 m
    wide, on a 0.8 m face)."""
    room = max(0.0, face(footprint, name).half_length_m - spacing.edge_margin_m)
    pairs = itertools.pairwise(widths_m)
    gaps = [max(spacing.spacing_m, 0.5 * (a + b) + spacing.clearance_m) for a, b in pairs]
    span = float(sum(gaps))
    if span > 2 * room + 1e-9:
        return None
    return [float(d) for d in -0.5 * span + np.concatenate([[0.0], np.cumsum(gaps)])]


def _along(footprint: tuple[float, ...], name: str, position_body: np.ndarray) -> float:
    """Where ``position_body`` (2,) projects on face ``name``, m along it from its centre."""
    f = face(footprint, name)
    return float((np.asarray(position_body, float) - f.centre) @ f.tangent)


def _columns(
    footprint: tuple[float, ...], team: Sequence[Placed], spacing: Spacing
) -> tuple[np.ndarray, np.ndarray]:
    """The team's pushes for the LPs: each robot's unit push at either end of its slot (``slots``: where the
    allocation may slide its contact point), [n; (r x n) / h] (h: ``half_diagonal_m``), and which robot
    each column is. ((3, 2n), (2n,))"""
    seats = [Seat(str(i), p.place.face, p.place.offset_m, p.width_m) for i, p in enumerate(team)]
    slot = slots(footprint, seats, spacing.edge_margin_m, spacing.spacing_m, spacing.clearance_m)
    lever = half_diagonal_m(footprint)
    columns, owner = [], []
    for i, p in enumerate(team):
        f = face(footprint, p.place.face)
        for d in slot[str(i)]:
            r = f.point(d)
            columns.append([f.normal[0], f.normal[1], (r[0] * f.normal[1] - r[1] * f.normal[0]) / lever])
            owner.append(i)
    return np.array(columns).reshape(-1, 3).T, np.array(owner, int)


def _left_out_rows(
    a: np.ndarray, w: np.ndarray, t: int, k: int, share: float, scaled: bool
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The LP rows (and right-hand sides) of instant ``t`` of ``k`` that bound what the pushes A F_t
    (``a``: (3, n)) leave out of the wrench asked, ``|x w_t - A F_t|_1 <= share x |w_t|_1``, through the
    residual's bounds e_t. Variables: F_0..F_{k-1} (n each), e_0..e_{k-1} (3 each), then x: the scale S
    of ``w`` (``scaled``, x w_t is asked) or the share left out z (w_t itself is asked)."""
    n = a.shape[1]
    size = k * (n + 3) + 1
    f_cols, e_cols = slice(t * n, (t + 1) * n), slice(k * n + 3 * t, k * n + 3 * t + 3)
    rows, rhs = [], []
    for sign in (1.0, -1.0):  # +-(asked - A F_t) <= e_t
        row = np.zeros((3, size))
        row[:, f_cols] = -sign * a
        row[:, e_cols] = -np.eye(3)
        if scaled:
            row[:, -1] = sign * w
        rows.append(row)
        rhs.append(np.zeros(3) if scaled else -sign * w)
    left_out = np.zeros((1, size))
    left_out[0, e_cols] = 1.0
    left_out[0, -1] = -share * float(np.abs(w).sum())
    rows.append(left_out)
    rhs.append(np.zeros(1))
    return rows, rhs


def team_strength(
    footprint: tuple[float, ...], demand: np.ndarray, team: Sequence[Placed], spacing: Spacing
) -> float:
    """S, N: the largest mu m g the team can push along the whole of ``demand`` (k, 3; ``demand.path_demand``)
    within each robot's limit, its contact point anywhere on its slot (as the allocation may slide it), and
    leaving out at most ``LEFT_OUT_SHARE`` of the push at any instant; 0 if some instant asks for a
    direction the team cannot push in. One LP: max S s.t. |S w_t - A F_t|_1 <= share S |w_t|_1, F_t >= 0,
    each robot's two columns summing to at most its limit, at every instant t."""
    if len(demand) == 0 or not team:
        return 0.0
    a, owner = _columns(footprint, team, spacing)
    k, n, m = len(demand), a.shape[1], len(team)
    size = k * (n + 3) + 1
    rows, rhs = [], []
    for t in range(k):
        block, bounds = _left_out_rows(a, demand[t], t, k, LEFT_OUT_SHARE, scaled=True)
        limits = np.zeros((m, size))
        for i in range(m):
            limits[i, t * n + np.flatnonzero(owner == i)] = 1.0
        rows += [*block, limits]
        rhs += [*bounds, np.array([p.limit_n for p in team])]
    cost = np.zeros(size)
    cost[-1] = -1.0
    result = linprog(cost, A_ub=np.vstack(rows), b_ub=np.concatenate(rhs), bounds=(0, None), method="highs")
    return float(result.x[-1]) if result.status == 0 else 0.0


def direction_shortfall(
    footprint: tuple[float, ...], demand: np.ndarray, team: Sequence[Placed], spacing: Spacing
) -> float:
    """The worst share of ``demand`` (k, 3) no pushes of the team can give, whatever their size: max over
    instants of min |w_t - A F_t|_1 / |w_t|_1 over F_t >= 0 (0: every direction is there, 1: none). One
    LP, for teams that have no strength yet (:func:`team_strength` is 0)."""
    if len(demand) == 0:
        return 0.0
    if not team:
        return 1.0
    a, _ = _columns(footprint, team, spacing)
    k = len(demand)
    rows, rhs = [], []
    for t in range(k):
        block, bounds = _left_out_rows(a, demand[t], t, k, 1.0, scaled=False)
        rows += block
        rhs += bounds
    cost = np.zeros(rows[0].shape[1])
    cost[-1] = 1.0
    result = linprog(cost, A_ub=np.vstack(rows), b_ub=np.concatenate(rhs), bounds=(0, None), method="highs")
    return float(result.x[-1]) if result.status == 0 else 1.0


def place_robot(
    footprint: tuple[float, ...],
    heading_body: np.ndarray,
    taken: Sequence[Placed],
    width_m: float,
    limit_n: float,
    spacing: Spacing,
    position_body: np.ndarray | None = None,
    demand: np.ndarray | None = None,
) -> Place:
    """The place of a robot ``width_m`` wide that pushes up to ``limit_n``, beside ``taken`` (the robots
    already placed); the robot is at ``position_body`` (2,, object frame) if known. ``demand`` (k, 3): the
    rest of the path's (``coordinator.demand.path_demand``); ``heading_body`` (2,, object frame, any length,
    zero: +x): the way the object is to go now (``Trajectory.way_to_go``), which ranks places that serve it
    alike.

    The places tried: on each face where the robot fits, its best spot (:func:`offset_on_face`) and the
    face's centre and ends, where they fit. Of these, in the heading's order of faces, each face's best spot
    first, then the rest nearest the robot: the first whose team is within ``TIE_SHARE`` of the strongest
    (:func:`team_strength`), or, while no place makes the team strong at all, the first face's best spot
    within ``TIE_SHARE`` of the least direction shortfall (:func:`direction_shortfall`). Without a demand
    (the path has ended or never moves), the first face's best spot. Where the robot fits nowhere, the spot
    that misses by least."""
    heading = np.asarray(heading_body, float)
    norm = float(np.linalg.norm(heading))
    heading = heading / norm if norm > 1e-9 else np.array([1.0, 0.0])
    others = [(p.place, p.width_m) for p in taken]
    tried: list[Place] = []
    best: tuple[float, Place] | None = None
    for name in faces_toward(footprint, heading):
        margin, offset = offset_on_face(footprint, name, others, width_m, spacing, position_body)
        if margin < -1e-9:
            if best is None or margin > best[0]:
                best = (margin, Place(name, offset))
            continue
        tried.append(Place(name, offset))
        if demand is None or len(demand) == 0:
            break
        candidates, margins = _spots(footprint, name, others, width_m, spacing)
        ends = (candidates[0], 0.0, candidates[-1])
        extra = {float(d) for d, m in zip(candidates, margins, strict=True)
                 if m >= -1e-9 and d != offset and any(abs(d - e) < 1e-9 for e in ends)}  # fmt: skip
        near = 0.0 if position_body is None else _along(footprint, name, position_body)
        tried += [Place(name, d) for d in sorted(extra, key=lambda d: (abs(d - near), d))]
    if not tried:
        assert best is not None  # FACES is not empty
        return best[1]
    if demand is None or len(demand) == 0 or len(tried) == 1:
        return tried[0]
    strength = [
        team_strength(footprint, demand, [*taken, Placed(p, width_m, limit_n)], spacing) for p in tried
    ]
    if max(strength) > STRONG_N:
        return next(p for p, s in zip(tried, strength, strict=True) if s >= (1 - TIE_SHARE) * max(strength))
    # no team yet: only each face's best spot, so a first robot is not sent across for a moment arm
    firsts = [p for i, p in enumerate(tried) if i == 0 or p.face != tried[i - 1].face]
    shortfall = [
        direction_shortfall(footprint, demand, [*taken, Placed(p, width_m, limit_n)], spacing) for p in firsts
    ]
    return next(p for p, s in zip(firsts, shortfall, strict=True) if s <= min(shortfall) + TIE_SHARE)


def place_team(
    footprint: tuple[float, ...],
    heading_body: np.ndarray,
    taken: Sequence[Placed],
    newcomers: Sequence[Newcomer],
    spacing: Spacing,
    demand: np.ndarray | None = None,
) -> list[Place]:
    """The places of ``newcomers`` placed together beside ``taken``, in their order: chosen one by one
    (:func:`place_robot`, each beside those chosen before), then handed out so that the robots walk least.

    The choice fixes which places the team takes; which robot goes where is another question. Chosen in id
    order, a third robot starting behind the box may be given the side place and a fourth starting beside
    the box the place behind: their ways cross. So the places go to the robots in the order, among those
    that give each place to a robot of the same width and limit (the team as strong as chosen), with the
    least sum of straight distances from each robot to its contact point; ties to the order chosen. Up to
    ``HAND_OUT_MAX`` robots, whose positions are all known."""
    places: list[Place] = []
    team = list(taken)
    for n in newcomers:
        place = place_robot(
            footprint, heading_body, team, n.width_m, n.limit_n, spacing, n.position_body, demand
        )
        places.append(place)
        team.append(Placed(place, n.width_m, n.limit_n))
    if len(newcomers) < 2 or len(newcomers) > HAND_OUT_MAX or any(n.position_body is None for n in newcomers):
        return places
    points = [face(footprint, p.face).point(p.offset_m) for p in places]

    def cost(order: tuple[int, ...]) -> float:
        return sum(float(np.linalg.norm(np.asarray(n.position_body) - points[j]))
                   for n, j in zip(newcomers, order, strict=True))  # fmt: skip

    best, best_cost = tuple(range(len(places))), math.inf
    for order in itertools.permutations(range(len(places))):
        alike = all((n.width_m, n.limit_n) == (newcomers[j].width_m, newcomers[j].limit_n)
                    for n, j in zip(newcomers, order, strict=True))  # fmt: skip
        if alike and (walked := cost(order)) < best_cost - 1e-9:
            best, best_cost = order, walked
    return [places[j] for j in best]
