"""robot_agent.modes: the approach / engage / push machine every kind runs, on hand-made geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from protocol.geometry import face
from protocol.messages import AgentMode, RobotAllocation
from robot_agent.modes import (
    AIM_AHEAD_M,
    APPROACH_LANE_M,
    REENGAGE_YAW_RAD,
    ContactTarget,
    FaceFollower,
    approach_aim,
    contact_target,
    detour_aim,
    next_mode,
)
from robot_agent.pusher.control import PusherGains
from robot_agent.route import inflate, ring_margin_m

from helpers import numpy_kernels

FOOTPRINT = (-0.4, 0.4, -0.3, 0.3)
LIMITS = PusherGains()
REACH = 0.1


def _allocation(face_name: str = "-x", offset: float = 0.0) -> RobotAllocation:
    f = face(FOOTPRINT, face_name)
    return RobotAllocation(robot_id="r1", active=True, face=face_name, force_n=10.0,
                           direction_body=tuple(f.normal), contact_point_body=tuple(f.point(offset)),
                           contact_offset_m=offset)  # fmt: skip


def _target(pose=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), face_name: str = "-x"):
    return contact_target(
        FOOTPRINT, _allocation(face_name), np.array(pose), np.array(vel), REACH, LIMITS.standoff_m
    )


def test_the_target_puts_the_plate_on_the_contact_point_and_pre_a_standoff_behind_it() -> None:
    target = _target(pose=(1.0, 2.0, math.pi / 2))  # the -x face now faces -y
    np.testing.assert_allclose(target.normal, [0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(target.contact_point, [1.0, 1.6], atol=1e-12)
    np.testing.assert_allclose(target.touching, [1.0, 1.5], atol=1e-12)
    np.testing.assert_allclose(target.pre, [1.0, 1.5 - LIMITS.standoff_m], atol=1e-12)
    assert target.yaw_rad == pytest.approx(math.pi / 2)


def test_the_contact_point_moves_with_the_objects_turn() -> None:
    target = _target(vel=(0.1, 0.0, 1.0))  # contact point at (-0.4, 0): the turn adds (0, -0.4) m/s
    np.testing.assert_allclose(target.contact_velocity, [0.1, -0.4], atol=1e-12)


def test_it_approaches_while_far_engages_at_pre_and_pushes_on_contact() -> None:
    target = _target()
    far = np.array([-1.5, 0.3])
    assert next_mode(AgentMode.IDLE, target.offsets(far, 0.0), False, 0.0, LIMITS) == AgentMode.APPROACH
    assert (
        next_mode(AgentMode.APPROACH, target.offsets(target.pre, 0.0), False, 0.0, LIMITS) == AgentMode.ENGAGE
    )
    turned = LIMITS.arrive_tol_rad * 1.5
    assert (
        next_mode(AgentMode.APPROACH, target.offsets(target.pre, turned), False, 0.0, LIMITS)
        == AgentMode.APPROACH
    )
    assert (
        next_mode(AgentMode.ENGAGE, target.offsets(target.touching, 0.0), True, 0.0, LIMITS) == AgentMode.PUSH
    )
    # touching while still far from pre (it was pushed into the object): engage, then push
    assert next_mode(AgentMode.APPROACH, target.offsets(far, 0.0), True, 0.0, LIMITS) == AgentMode.PUSH


def test_a_push_survives_a_short_loss_and_re_engages_after_lost_after_s() -> None:
    target = _target()
    short, long = 0.5 * LIMITS.lost_after_s, 1.5 * LIMITS.lost_after_s
    assert (
        next_mode(AgentMode.PUSH, target.offsets(target.touching, 0.0), False, short, LIMITS)
        == AgentMode.PUSH
    )
    assert (
        next_mode(AgentMode.PUSH, target.offsets(target.touching, 0.0), False, long, LIMITS)
        == AgentMode.ENGAGE
    )


@pytest.mark.parametrize(
    ("offset", "yaw"),
    [
        ((0.0, LIMITS.reapproach_dist_m * 1.2), 0.0),  # to the side of its contact point
        ((-2.5 * LIMITS.standoff_m, 0.0), 0.0),  # far behind it
        ((0.0, 0.0), REENGAGE_YAW_RAD * 1.2),  # turned away
    ],
)
def test_an_engage_gone_astray_approaches_again(offset: tuple[float, float], yaw: float) -> None:
    target = _target()
    where = target.touching + np.array(offset)
    assert next_mode(AgentMode.ENGAGE, target.offsets(where, yaw), False, 0.0, LIMITS) == AgentMode.APPROACH
    assert (
        next_mode(AgentMode.ENGAGE, target.offsets(target.touching, 0.0), False, 0.0, LIMITS)
        == AgentMode.ENGAGE
    )


def test_a_base_coming_from_the_side_lines_up_behind_its_lane_before_heading_in() -> None:
    n, t = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    target = ContactTarget(normal=n, tangent=t, contact_point=np.array([-0.4, 0.0]),
                           contact_velocity=np.zeros(2), yaw_rad=0.0, touching=np.array([-0.67, 0.0]),
                           pre=np.array([-0.82, 0.0]))  # fmt: skip
    aim, lining_up = approach_aim(target, target.offsets(np.array([-1.3, 1.5]), 0.0), False)
    assert lining_up and np.allclose(aim, [-0.82 - APPROACH_LANE_M, 0.0])  # not through its neighbours
    aim, lining_up = approach_aim(target, target.offsets(np.array([-1.4, 0.3]), 0.0), lining_up)
    assert lining_up  # still to the side: keeps lining up, though no longer far
    aim, lining_up = approach_aim(target, target.offsets(np.array([-1.42, 0.01]), 0.0), lining_up)
    assert not lining_up and np.allclose(aim, target.pre)
    # a base starting just behind its place (a scenario's start) heads straight in
    aim, lining_up = approach_aim(target, target.offsets(np.array([-1.3, 0.15]), 0.0), False)
    assert not lining_up and np.allclose(aim, target.pre)


MARGIN = ring_margin_m(0.54, 0.18)


def _depth(point: np.ndarray, rect: tuple[float, ...]) -> float:
    """How far inside ``rect`` a point is (m; <= 0 outside)."""
    return min(point[0] - rect[0], rect[1] - point[0], point[1] - rect[2], rect[3] - point[1])


def test_a_base_in_its_lane_needs_no_detour() -> None:
    target = _target(face_name="-x")
    assert (
        detour_aim(target, target.offsets(target.pre, 0.0), FOOTPRINT, np.zeros(3), target.pre, MARGIN)
        is None
    )
    behind = target.pre - np.array([1.0, 0.3])
    assert detour_aim(target, target.offsets(behind, 0.0), FOOTPRINT, np.zeros(3), behind, MARGIN) is None


@pytest.mark.parametrize("yaw", [0.0, 0.7])
def test_a_base_sent_to_the_far_face_walks_round_the_ring_never_through_it(yaw: float) -> None:
    """From the -x face to the +x face: step out, round two corners, into the +x lane; on the way, no aim is
    across the inflated footprint (in the object frame)."""
    pose = np.array([0.3, -0.2, yaw])
    rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    target = _target(pose=tuple(pose), face_name="+x")
    rect = inflate(FOOTPRINT, MARGIN)
    base = pose[:2] + rot @ np.array([-0.4 - REACH, 0.1])  # against the -x face
    leaving = detour_aim(target, target.offsets(base, yaw), FOOTPRINT, pose, base, MARGIN)
    assert leaving is not None and leaving.near  # it keeps its heading while next to the object
    for _ in range(400):
        detour = detour_aim(target, target.offsets(base, yaw), FOOTPRINT, pose, base, MARGIN)
        if detour is None:
            break
        here, aim = (rot.T @ (v - pose[:2]) for v in (base, detour.aim))
        # never deeper into the ring than it is (it steps out of it first), but for the corner it is passing
        legs = [here + u * (aim - here) for u in np.linspace(0.0, 1.0, 21)]
        assert max(_depth(v, rect) for v in legs) <= max(_depth(here, rect), AIM_AHEAD_M) + 1e-9
        assert detour.near == (_depth(here, rect) > 0)
        step = detour.aim - base
        base = base + min(0.05, float(np.linalg.norm(step))) * step / max(float(np.linalg.norm(step)), 1e-12)
    else:
        pytest.fail("the detour never ended")
    assert rot.T @ (base - pose[:2]) @ np.array([1.0, 0.0]) > 0.4  # it ended beyond the +x face


def test_a_face_change_is_not_believed_touching_until_the_old_face_is_let_go() -> None:
    follower = FaceFollower()
    assert follower.update("-x", True) == (False, True)
    assert follower.update("+y", True) == (True, False)  # still against -x: not the new face's contact
    assert follower.update("+y", True) == (False, False)
    assert follower.update("+y", False) == (False, False)
    assert follower.update("+y", True) == (False, True)  # touched again: on +y now


@pytest.mark.parametrize("face_name", ["-x", "+x", "-y", "+y"])
def test_the_plain_float_target_and_offsets_equal_the_numpy_array_forms_on_random_poses(face_name) -> None:
    rng = np.random.default_rng(6)
    for _ in range(30):
        allocation = _allocation(face_name, offset=rng.uniform(-0.2, 0.2))
        pose, vel = rng.normal(size=3) * (1.0, 1.0, 3.0), rng.normal(size=3)
        target = contact_target(FOOTPRINT, allocation, pose, vel, REACH, LIMITS.standoff_m)
        ref = numpy_kernels.contact_target(FOOTPRINT, face_name, np.array(allocation.direction_body),
                                           np.array(allocation.contact_point_body), pose, vel, REACH,
                                           LIMITS.standoff_m)  # fmt: skip
        for name, value in ref.items():
            np.testing.assert_allclose(getattr(target, name), value, rtol=0, atol=1e-12, err_msg=name)
        position, yaw = rng.normal(size=2), rng.uniform(-np.pi, np.pi)
        offsets = target.offsets(position, yaw)
        rel = position - ref["touching"]
        assert offsets.along_m == pytest.approx(rel @ ref["normal"], abs=1e-12)
        assert offsets.lateral_m == pytest.approx(rel @ ref["tangent"], abs=1e-12)
        assert offsets.to_pre_m == pytest.approx(np.linalg.norm(position - ref["pre"]), abs=1e-12)
