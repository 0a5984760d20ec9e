"""An extra robot of ``--id auto`` (every robot of the scenario held): its id and where it is spawned."""

from __future__ import annotations

import math

import numpy as np
import pytest

from protocol.geometry import rotation
from protocol.scenario import RobotSpec, Roster, TrajectorySpec
from protocol.trajectory import Trajectory
from robot_agent.claim import STANDBY_BEHIND_M, STANDBY_SPACING_M, extra_id, standby_pose

FOOTPRINT = (-0.3, 0.3, -0.2, 0.2)
"""a 0.6 x 0.4 m box, p at its centre"""


def _roster(*ids: str) -> Roster:
    return Roster("wire", tuple(RobotSpec(i, "-x", 0.0, (-1.0, 0.0, 0.0), 0.0) for i in ids))


def _line(heading_rad: float) -> Trajectory:
    """From (1, 2) 2 m along ``heading_rad``, the object's yaw held at 0.3 rad, over 10 s."""
    end = (1.0 + 2.0 * math.cos(heading_rad), 2.0 + 2.0 * math.sin(heading_rad), 0.3)
    spec = TrajectorySpec(kind="line", times_s=(0.0, 10.0), points=((1.0, 2.0, 0.3), end))
    return Trajectory.from_spec(spec)


def test_extra_id_is_the_first_r_n_neither_the_scenario_nor_anyone_holds() -> None:
    assert extra_id(_roster("r1", "r2"), {"r1", "r2"}) == "r3"
    assert extra_id(_roster("r1", "r2"), {"r1", "r2", "r3", "r9"}) == "r4"
    assert extra_id(_roster("a", "b"), {"a", "b"}) == "r1"
    assert extra_id(_roster("r2"), {"r2", "r1"}) == "r3"


@pytest.mark.parametrize("heading_rad", [0.0, 0.5 * math.pi, 2.5])
def test_standby_pose_is_behind_the_face_the_desired_motion_pushes_on_facing_the_object(
    heading_rad: float,
) -> None:
    trajectory = _line(heading_rad)
    x, y, yaw = standby_pose(trajectory, 5.0, FOOTPRINT, 0)
    q = trajectory.sample(5.0).q
    body = rotation(float(q[2])).T @ (np.array([x, y]) - q[:2])
    # behind the object along the way it goes, outside the footprint by the stand-by distance
    heading_body = rotation(float(q[2])).T @ np.array([math.cos(heading_rad), math.sin(heading_rad)])
    along = float(body @ heading_body)
    assert along < -0.2 - 0.5 * STANDBY_BEHIND_M
    inside = -0.3 <= body[0] <= 0.3 and -0.2 <= body[1] <= 0.2
    assert not inside
    # facing the object's centre: walking straight ahead reaches the face without crossing the object
    to_centre = -body / np.linalg.norm(body)
    facing_body = rotation(float(q[2])).T @ np.array([math.cos(yaw), math.sin(yaw)])
    assert float(facing_body @ to_centre) > 0.99


def test_extras_stand_by_side_by_side_apart() -> None:
    poses = [np.array(standby_pose(_line(0.0), 2.0, FOOTPRINT, i)[:2]) for i in range(4)]
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(poses) for b in poses[i + 1 :]]
    assert min(gaps) >= STANDBY_SPACING_M - 1e-9
    yaws = {round(standby_pose(_line(0.0), 2.0, FOOTPRINT, i)[2], 9) for i in range(4)}
    assert len(yaws) == 1  # all face the object's trailing face


def test_standby_pose_after_the_path_ends_is_behind_the_final_pose() -> None:
    x, y, _ = standby_pose(_line(0.0), 30.0, FOOTPRINT, 0)
    q = _line(0.0).sample(30.0).q
    body = rotation(float(q[2])).T @ (np.array([x, y]) - q[:2])
    assert body[0] == pytest.approx(-0.3 - STANDBY_BEHIND_M) and body[1] == pytest.approx(0.0)


def test_standby_pose_before_the_path_moves_is_behind_the_face_its_motion_will_push_on() -> None:
    # the path holds its first pose until 1 s, then goes along the object's +y (world heading 0.3 + pi/2)
    end = (1.0 + 2.0 * math.cos(0.3 + math.pi / 2), 2.0 + 2.0 * math.sin(0.3 + math.pi / 2), 0.3)
    spec = TrajectorySpec(kind="line", times_s=(1.0, 11.0), points=((1.0, 2.0, 0.3), end))
    x, y, _ = standby_pose(Trajectory.from_spec(spec), 0.0, FOOTPRINT, 0)
    body = rotation(0.3).T @ (np.array([x, y]) - np.array([1.0, 2.0]))
    assert body[1] == pytest.approx(-0.2 - STANDBY_BEHIND_M) and body[0] == pytest.approx(0.0)  # not -x
