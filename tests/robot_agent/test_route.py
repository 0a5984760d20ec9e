"""robot_agent.route: the shortest way around the object's inflated footprint, never through it."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from robot_agent.route import (
    crosses,
    enters,
    inflate,
    inside,
    path_length_m,
    ring_margin_m,
    route,
    step_out,
)

RECT = (-1.0, 1.0, -1.0, 1.0)


def _clear(start: tuple[float, float], path: list[tuple[float, float]], rect) -> bool:
    """Whether every leg of the polyline stays out of the rectangle's interior (checked by sampling too)."""
    points = [start, *path]
    for a, b in itertools.pairwise(points):
        if crosses(a, b, rect):
            return False
        for u in np.linspace(0.0, 1.0, 101):
            if inside((a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])), rect):
                return False
    return True


def test_a_segment_through_the_rectangle_crosses_and_one_along_a_side_or_past_a_corner_does_not() -> None:
    assert crosses((-2.0, 0.0), (2.0, 0.0), RECT)
    assert crosses((-2.0, 0.5), (0.0, 0.0), RECT)
    assert not crosses((-1.0, -2.0), (-1.0, 2.0), RECT)  # along the -x side
    assert not crosses((-2.0, 0.0), (0.0, 2.0), RECT)  # through the corner (-1, 1) only
    assert not crosses((-3.0, 2.0), (3.0, 2.0), RECT)
    assert not crosses((-3.0, -3.0), (-2.0, 3.0), RECT)


def test_the_route_from_one_side_to_the_opposite_one_is_the_shortest_one_round_two_corners() -> None:
    path = route((-3.0, 0.0), (3.0, 0.0), RECT)
    assert len(path) == 3 and path[-1] == (3.0, 0.0)
    assert path_length_m((-3.0, 0.0), path) == pytest.approx(2 * math.sqrt(5.0) + 2.0)
    assert _clear((-3.0, 0.0), path, RECT)


def test_the_route_goes_round_the_short_way() -> None:
    path = route((-3.0, 0.4), (3.0, 0.4), RECT)
    assert all(y > 0.0 for _, y in path)  # over the top, the side it starts nearer
    path = route((-3.0, -0.4), (0.5, -1.2), RECT)
    assert path == [(-1.0, -1.0), (0.5, -1.2)]


def test_a_clear_goal_is_reached_in_a_straight_line() -> None:
    assert route((-3.0, 2.0), (3.0, 2.5), RECT) == [(3.0, 2.5)]


def test_a_start_inside_the_ring_steps_straight_out_through_the_nearest_side_first() -> None:
    start = (-0.8, 0.3)  # next to the -x side
    assert step_out(start, RECT) == (-1.0, 0.3)
    path = route(start, (0.3, 3.0), RECT)
    assert path[0] == (-1.0, 0.3) and path[1] == (-1.0, 1.0) and path[-1] == (0.3, 3.0)
    assert _clear(path[0], path[1:], RECT)


def test_a_goal_inside_the_ring_is_entered_straight_through_its_side() -> None:
    path = route((-3.0, 0.0), (0.0, 0.8), RECT)  # the goal: a lane into the +y side
    assert path[-2:] == [(0.0, 1.0), (0.0, 0.8)]
    assert _clear((-3.0, 0.0), path[:-1], RECT)


@pytest.mark.parametrize("seed", range(20))
def test_random_routes_never_enter_the_ring_and_go_round_it_at_most_once(seed: int) -> None:
    rng = np.random.default_rng(seed)
    half = rng.uniform(0.2, 0.8, size=4)
    rect = inflate((-half[0], half[1], -half[2], half[3]), 0.7)

    def outside_point() -> tuple[float, float]:
        while True:
            p = (float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3)))
            if not inside(p, rect):
                return p

    start, goal = outside_point(), outside_point()
    path = route(start, goal, rect)
    assert path[-1] == goal and _clear(start, path, rect)
    perimeter = 2 * (rect[1] - rect[0] + rect[3] - rect[2])
    assert path_length_m(start, path) <= math.dist(start, goal) + perimeter


def test_the_ring_passes_a_robot_at_a_face_with_room_to_spare() -> None:
    # a pusher at a face reaches 0.52 m out (plate reach 0.27 m, body half length 0.25 m)
    margin = ring_margin_m(0.54, 0.18)
    assert margin - 0.5 * 0.18 > 0.52


def _polygon_clear(start: tuple[float, float], path: list[tuple[float, float]], polygon) -> bool:
    """Whether every leg of the polyline stays out of the convex polygon's interior, by sampling: the oracle
    for ``enters``."""
    corners = np.asarray(polygon)
    edges = np.roll(corners, -1, axis=0) - corners
    for a, b in itertools.pairwise([start, *path]):
        for u in np.linspace(0.0, 1.0, 401):
            point = np.array([a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])])
            rel = point - corners
            if np.all(edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0] > 1e-6):
                return False
    return True


PILLAR = tuple((-2.0 + 0.4 * math.cos(a), 0.4 * math.sin(a)) for a in np.arange(8) * math.pi / 4)
"""an octagon of circumradius 0.4 m between a robot at (-3, 0) and the ring's -x side"""


def test_a_segment_through_an_obstacle_enters_it_and_one_along_a_side_or_beside_it_does_not() -> None:
    square = ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0))
    assert enters((-1.0, 0.5), (2.0, 0.5), square) and enters((0.5, 0.5), (0.6, 0.6), square)
    assert not enters((-1.0, 0.0), (2.0, 0.0), square)  # along a side
    assert not enters((-1.0, 1.5), (2.0, 1.5), square) and not enters((1.5, -1.0), (2.5, 2.0), square)


def test_the_way_to_the_object_goes_round_an_obstacle_in_it_and_no_farther_than_it_must() -> None:
    start, goal = (-3.0, 0.0), (-1.0, 0.0)  # goal: on the ring's -x side
    assert route(start, goal, RECT) == [goal]
    path = route(start, goal, RECT, [PILLAR])
    assert path[-1] == goal and len(path) > 1
    assert _polygon_clear(start, path, PILLAR) and _clear(start, path, RECT)
    # round the octagon's nearer corners: its half width each way, not a long way round
    assert path_length_m(start, path) < math.dist(start, goal) + 2 * 0.4


@pytest.mark.parametrize("seed", range(20))
def test_random_routes_round_the_ring_never_enter_an_obstacle_beside_it(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    rect = inflate((-0.5, 0.5, -0.3, 0.3), 0.7)
    centre = np.array([rng.uniform(-2.5, 2.5), rng.uniform(-2.5, 2.5)])
    size = rng.uniform(0.2, 0.8, 2)
    turn = rng.uniform(-3.0, 3.0)
    c, s = math.cos(turn), math.sin(turn)
    box = tuple(tuple(centre + np.array([[c, -s], [s, c]]) @ (size * corner))
                for corner in np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) / 2)  # fmt: skip

    def outside_point() -> tuple[float, float]:
        while True:
            p = (float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3)))
            if not inside(p, rect) and _polygon_clear(p, [p], box):
                return p

    start, goal = outside_point(), outside_point()
    path = route(start, goal, rect, [box])
    assert path[-1] == goal and _clear(start, path, rect)
    if not any(inside(corner, rect) for corner in box):  # else it may have no way but the ring's alone
        assert _polygon_clear(start, path, box)


Point = tuple[float, float]


def _nearest_m(start: Point, path: list[Point], centre: Point) -> float:
    """How near the polyline comes to ``centre``, by sampling."""
    return min(
        math.dist((a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])), centre)
        for a, b in itertools.pairwise([start, *path])
        for u in np.linspace(0.0, 1.0, 401)
    )


def _to_boundary_m(point: tuple[float, float], polygon) -> float:
    """How far ``point`` is from the polygon's boundary (the nearest point of its sides)."""
    p = np.asarray(point)
    gaps = []
    for a, b in itertools.pairwise([*map(np.asarray, polygon), np.asarray(polygon[0])]):
        t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        gaps.append(float(np.linalg.norm(a + t * (b - a) - p)))
    return min(gaps)


def test_a_walker_within_an_obstacles_margin_backs_straight_out_of_it_and_then_keeps_clear() -> None:
    start, goal = (-2.05, -0.3), (-1.0, 0.8)  # 0.3 m from the octagon's centre, inside it; goal on the ring
    assert not _polygon_clear(start, [start], PILLAR)
    path = route(start, goal, RECT, [PILLAR])
    assert path[-1] == goal and _clear(start, path, RECT)
    first = path[0]  # out by the shortest way, then round it
    assert math.dist(start, first) == pytest.approx(_to_boundary_m(start, PILLAR), abs=1e-6)
    assert _polygon_clear(first, path[1:], PILLAR)
    assert _nearest_m(start, path, (-2.0, 0.0)) == pytest.approx(math.dist(start, (-2.0, 0.0)), abs=1e-3)


BIG = tuple((-1.6 + 0.8 * math.cos(a), 0.8 * math.sin(a)) for a in np.arange(8) * math.pi / 4)
"""an octagon of circumradius 0.8 m whose margin reaches over the ring's -x side"""


def test_a_goal_within_an_obstacles_margin_is_walked_to_round_it_and_no_nearer_to_it_than_the_goal() -> None:
    start, goal = (-3.0, -0.1), (-1.0, 0.25)  # the goal on the ring's -x side, within the octagon
    assert not _polygon_clear(goal, [goal], BIG)
    path = route(start, goal, RECT, [BIG])
    assert path[-1] == goal and _clear(start, path, RECT)
    # round the octagon to the nearest point of its boundary outside the ring, then straight to the goal
    assert _polygon_clear(start, path[:-1], BIG)
    assert path[-2][0] == pytest.approx(-1.0) and path[-2][1] > goal[1]
    assert _nearest_m(start, path, (-1.6, 0.0)) == pytest.approx(math.dist(goal, (-1.6, 0.0)), abs=1e-3)


def test_a_robot_leaving_a_face_with_an_obstacle_behind_it_steps_out_through_a_side_clear_of_it() -> None:
    start, goal = (-0.7, 0.3), (0.0, 1.0)  # at the -x face; the goal on the ring's +y side
    behind = ((-1.3, -0.2), (-0.9, -0.2), (-0.9, 0.8), (-1.3, 0.8))  # its margin reaches into the ring
    assert route(start, goal, RECT)[0] == (-1.0, 0.3)  # with nothing behind, straight back
    path = route(start, goal, RECT, [behind])
    assert path[0] == (-0.7, 1.0) and path[-1] == goal  # up through +y, the nearest clear side
    assert _polygon_clear(start, path, behind)
