"""A robot that names no place gets one from the coordinator: the face the object is to move away from, at
the free spot nearest the robot, or, where it is not known, farthest from the robots already there."""

from __future__ import annotations

import numpy as np
import pytest

from coordinator.placement import Place, place_robot, way_to_go
from protocol.scenario import TrajectorySpec
from protocol.trajectory import Trajectory

FOOTPRINT = (-0.4, 0.4, -0.3, 0.3)  # push_line's 0.8 x 0.6 box about its centre


def _place(taken: list[tuple[Place, float]], heading=(1.0, 0.0)) -> Place:
    return place_robot(FOOTPRINT, np.array(heading), taken, 0.18, 0.2, 0.02, 0.1)


def test_an_empty_team_is_placed_behind_the_object_at_the_centre_of_the_face() -> None:
    assert _place([]) == Place("-x", 0.0)
    assert _place([], heading=(0.0, -2.0)) == Place("+y", 0.0)


def test_a_newcomer_goes_between_robots_with_room_for_it() -> None:
    team = [(Place("-x", -0.2), 0.18), (Place("-x", 0.2), 0.18)]
    assert _place(team) == Place("-x", pytest.approx(0.0))


def test_a_newcomer_takes_the_widest_room_left_on_the_face() -> None:
    assert _place([(Place("-x", -0.2), 0.18)]).offset_m == pytest.approx(0.2)


def test_a_full_face_sends_the_newcomer_to_a_side_face_never_the_front() -> None:
    team = [(Place("-x", d), 0.18) for d in (-0.2, 0.0, 0.2)]
    assert _place(team).face in ("-y", "+y")


def test_a_robot_whose_place_is_known_takes_the_fitting_spot_nearest_it() -> None:
    def near(taken, where):
        return place_robot(FOOTPRINT, np.array((1.0, 0.0)), taken, 0.18, 0.2, 0.02, 0.1, np.array(where))

    # two robots placed one after the other from behind either end of -x take those ends: they do not cross
    first = near([], (-1.3, -0.35))
    second = near([(first, 0.18)], (-1.3, 0.35))
    assert first == Place("-x", pytest.approx(-0.2)) and second == Place("-x", pytest.approx(0.2))
    # next to a robot already there, the nearest spot a gap away
    assert near([(Place("-x", 0.0), 0.18)], (-1.0, 0.05)).offset_m == pytest.approx(0.2)


def test_while_the_path_waits_the_way_to_go_is_where_its_motion_will_lead() -> None:
    # the path holds its first pose until 1 s, then moves the box sideways, toward +y
    path = Trajectory.from_spec(TrajectorySpec(kind="line", times_s=(1.0, 11.0), yaw="given",
                                               points=((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))))  # fmt: skip
    at_start = np.zeros(3)
    way = way_to_go(path, 0.0, at_start)
    assert way[1] > 0 and abs(way[0]) < 1e-9
    assert _place([], heading=way) == Place("-y", 0.0)  # not -x, the face behind a box at rest
    assert way_to_go(path, 5.0, at_start)[1] > 0  # moving: the desired velocity
    # after the path: toward the target from where the box is, nothing once it is there
    np.testing.assert_allclose(way_to_go(path, 12.0, np.array([0.0, 0.8, 0.0])), [0.0, 0.2], atol=1e-9)
    np.testing.assert_allclose(way_to_go(path, 12.0, np.array([0.0, 1.0, 0.0])), [0.0, 0.0], atol=1e-9)
