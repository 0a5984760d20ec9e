"""A robot that names no place gets one from the coordinator: the face that makes the team strongest over the
rest of the path (the way the object is to go breaking ties), at the free spot nearest the robot, or, where
it is not known, farthest from the robots already there."""

from __future__ import annotations

import numpy as np
import pytest

from coordinator.demand import path_demand
from coordinator.placement import (
    LEFT_OUT_SHARE,
    Newcomer,
    Place,
    Placed,
    Spacing,
    direction_shortfall,
    place_robot,
    place_team,
    team_strength,
)
from protocol.scenario import TrajectorySpec
from protocol.trajectory import Trajectory

FOOTPRINT = (-0.4, 0.4, -0.3, 0.3)  # push_line's 0.8 x 0.6 box about its centre
SPACING = Spacing(0.2, 0.02, 0.1)
WIDTH_M, LIMIT_N = 0.18, 36.0


def _robot(face: str, offset_m: float = 0.0) -> Placed:
    return Placed(Place(face, offset_m), WIDTH_M, LIMIT_N)


def _place(taken: list[Placed], heading=(1.0, 0.0), demand: np.ndarray | None = None) -> Place:
    return place_robot(FOOTPRINT, np.array(heading), taken, WIDTH_M, LIMIT_N, SPACING, None, demand)


def _line(heading_rad: float, yaw_rad: float = 0.0) -> Trajectory:
    """1.5 m at constant yaw, heading ``heading_rad`` off the world's x, from t = 1 s to 16 s."""
    end = (1.5 * np.cos(heading_rad), 1.5 * np.sin(heading_rad), yaw_rad)
    spec = TrajectorySpec(kind="line", times_s=(1.0, 16.0), yaw="given", points=((0.0, 0.0, yaw_rad), end))
    return Trajectory.from_spec(spec)


def test_an_empty_team_is_placed_behind_the_object_at_the_centre_of_the_face() -> None:
    assert _place([]) == Place("-x", 0.0)
    assert _place([], heading=(0.0, -2.0)) == Place("+y", 0.0)


def test_a_newcomer_goes_between_robots_with_room_for_it() -> None:
    team = [_robot("-x", -0.2), _robot("-x", 0.2)]
    assert _place(team) == Place("-x", pytest.approx(0.0))


def test_a_newcomer_takes_the_widest_room_left_on_the_face() -> None:
    assert _place([_robot("-x", -0.2)]).offset_m == pytest.approx(0.2)


def test_a_full_face_sends_the_newcomer_to_a_side_face_never_the_front() -> None:
    team = [_robot("-x", d) for d in (-0.2, 0.0, 0.2)]
    assert _place(team).face in ("-y", "+y")


def test_a_robot_whose_place_is_known_takes_the_fitting_spot_nearest_it() -> None:
    def near(taken, where):
        return place_robot(FOOTPRINT, np.array((1.0, 0.0)), taken, WIDTH_M, LIMIT_N, SPACING, np.array(where))

    # two robots placed one after the other from behind either end of -x take those ends: they do not cross
    first = near([], (-1.3, -0.35))
    second = near([Placed(first, WIDTH_M, LIMIT_N)], (-1.3, 0.35))
    assert first == Place("-x", pytest.approx(-0.2)) and second == Place("-x", pytest.approx(0.2))
    # next to a robot already there, the nearest spot a gap away
    assert near([_robot("-x")], (-1.0, 0.05)).offset_m == pytest.approx(0.2)


def test_while_the_path_waits_the_way_to_go_is_where_its_motion_will_lead() -> None:
    # the path holds its first pose until 1 s, then moves the box sideways, toward +y
    path = Trajectory.from_spec(TrajectorySpec(kind="line", times_s=(1.0, 11.0), yaw="given",
                                               points=((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))))  # fmt: skip
    at_start = np.zeros(3)
    way = path.way_to_go(0.0, at_start)
    assert way[1] > 0 and abs(way[0]) < 1e-9
    assert _place([], heading=way) == Place("-y", 0.0)  # not -x, the face behind a box at rest
    assert path.way_to_go(5.0, at_start)[1] > 0  # moving: the desired velocity
    # after the path: toward the target from where the box is, nothing once it is there
    np.testing.assert_allclose(path.way_to_go(12.0, np.array([0.0, 0.8, 0.0])), [0.0, 0.2], atol=1e-9)
    np.testing.assert_allclose(path.way_to_go(12.0, np.array([0.0, 1.0, 0.0])), [0.0, 0.0], atol=1e-9)


def test_a_team_is_as_strong_as_the_heaviest_sliding_object_it_can_push_along_the_whole_path() -> None:
    straight, sideways = path_demand(FOOTPRINT, _line(0.0), 0.0), path_demand(FOOTPRINT, _line(1.0), 0.0)
    behind = [_robot("-x", -0.2), _robot("-x", 0.2)]
    # straight ahead, two robots behind push mu m g up to both their limits (and the share it may leave
    # out); the limits scale it
    given = 1 - LEFT_OUT_SHARE
    strength = team_strength(FOOTPRINT, straight, behind, SPACING)
    assert strength == pytest.approx(2 * LIMIT_N / given, rel=1e-3)
    doubled = [Placed(p.place, WIDTH_M, 2 * LIMIT_N) for p in behind]
    assert team_strength(FOOTPRINT, straight, doubled, SPACING) == pytest.approx(2 * strength, rel=1e-6)
    # 1 rad off the box's axis, pushes along +x alone cannot slide it: no strength, and a share left out
    assert team_strength(FOOTPRINT, sideways, behind, SPACING) == 0.0
    assert direction_shortfall(FOOTPRINT, sideways, behind, SPACING) > 0.3
    assert direction_shortfall(FOOTPRINT, straight, behind, SPACING) == pytest.approx(0.0, abs=1e-6)
    # with one robot beside it, the team pushes the way the path goes: the sin 1 share across limits it,
    # less what may be left out (5 % of |w|_1, which is about 1.4 |w|)
    beside = [_robot("-x"), _robot("-y")]
    strength = team_strength(FOOTPRINT, sideways, beside, SPACING)
    assert LIMIT_N / np.sin(1.0) < strength < LIMIT_N / (np.sin(1.0) - 2 * LEFT_OUT_SHARE)


def test_robots_without_faces_are_placed_where_the_whole_path_needs_them() -> None:
    sideways = path_demand(FOOTPRINT, _line(1.0), 0.0)
    # the path heads 1 rad off the box's +x: the first robot goes where most of it is pushed, the second
    # beside it, though the way to go points between them (-y first for the heading alone)
    first = _place([], heading=(np.cos(1.0), np.sin(1.0)), demand=sideways)
    second = _place([Placed(first, WIDTH_M, LIMIT_N)], heading=(np.cos(1.0), np.sin(1.0)), demand=sideways)
    assert {first.face, second.face} == {"-x", "-y"}
    # straight ahead, the second joins the first behind the box
    straight = path_demand(FOOTPRINT, _line(0.0), 0.0)
    assert _place([_robot("-x", -0.2)], demand=straight) == Place("-x", pytest.approx(0.2))
    # a path that turns the box to head 1 rad left of where it goes (yaw -1 rad, heading 0): -y again
    turned = path_demand(FOOTPRINT, _line(0.0, yaw_rad=-1.0), 0.0)
    assert _place([_robot("-x")], heading=(np.cos(1.0), np.sin(1.0)), demand=turned).face == "-y"


def test_robots_placed_together_go_to_the_places_nearest_them_so_their_ways_do_not_cross() -> None:
    sideways = path_demand(FOOTPRINT, _line(1.0), 0.0)
    heading = np.array((np.cos(1.0), np.sin(1.0)))
    behind, beside = np.array((-1.0, 0.0)), np.array((0.0, -1.0))  # object frame: off -x, off -y

    def faces(*positions: np.ndarray) -> list[str]:
        arriving = [Newcomer(WIDTH_M, LIMIT_N, p) for p in positions]
        return [p.face for p in place_team(FOOTPRINT, heading, [], arriving, SPACING, sideways)]

    # the team takes -x and -y whoever is placed first; each robot gets the one in front of it
    assert faces(behind, beside) == ["-x", "-y"]
    assert faces(beside, behind) == ["-y", "-x"]
