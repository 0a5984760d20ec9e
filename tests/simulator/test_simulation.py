"""The simulator's world in-process: spawning robots, the motor law, commands, determinism."""

from __future__ import annotations

import dataclasses
import math
import re

import mujoco
import numpy as np
import pytest

from protocol.command_mac import CommandKey
from protocol.messages import RobotCommand, SpawnRequest
from robot_agent.pusher.description import pusher_mjcf
from simulator.robots import CommandRejected, CommandReplayed, SpawnError, motor_torque
from simulator.simulation import Simulation, carry_state

from helpers.worlds import scenario

PUSHER = pusher_mjcf()
LEG = "<body><freejoint/><geom size='0.1'/><body><joint name='j'/><geom size='0.1'/></body></body>"


def _request(
    robot_id: str = "r1", pose: tuple[float, float, float] = (-2.0, 0.0, 0.0), mjcf: str = PUSHER
) -> SpawnRequest:
    return SpawnRequest(robot_id=robot_id, kind="pusher", mjcf=mjcf, initial_pose=pose, at_step=0)


def _command(robot_id: str, key: str, tau: tuple[float, ...], step: int = 0) -> RobotCommand:
    """A command signed with ``key`` (a spawn reply's ``command_key``)."""
    zeros = (0.0,) * len(tau)
    key_ = CommandKey.from_hex(key)
    return key_.sign(robot_id, step, step + 1, q=zeros, dq=zeros, kp=zeros, kd=zeros, tau=tau)


def _sliding_sim() -> Simulation:
    """A box sliding under a constant push, so its state changes every step."""
    sim = Simulation(scenario(terrain=[{"friction": 0.2, "region": [-20.0, 20.0, -20.0, 20.0]}]))
    sim.data.xfrc_applied[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "object")] = [
        15,
        3,
        0,
        0,
        0,
        1,
    ]
    return sim


def test_motor_law_is_pd_plus_feedforward_clipped_to_the_limit() -> None:
    command = np.array([[1.0, 0.0], [0.0, 0.0], [10.0, 10.0], [2.0, 2.0], [1.0, -1.0]])
    tau = motor_torque(command, q=np.array([0.5, 0.0]), dq=np.array([1.0, 0.0]), limit=np.array([100.0, 0.5]))
    np.testing.assert_allclose(tau, [1.0 + 10.0 * 0.5 - 2.0 * 1.0, -0.5])


def test_motors_are_off_before_the_first_command() -> None:
    assert np.all(motor_torque(None, np.ones(3), np.ones(3), np.full(3, 40.0)) == 0.0)


def test_spawned_pusher_stands_at_its_initial_pose() -> None:
    sim = Simulation(scenario())
    sim.add_robot(_request(pose=(-2.0, 1.0, 0.5)))
    state = sim.robot_state("r1")
    np.testing.assert_allclose(state.joint_q, [-2.0, 1.0, 0.5])
    np.testing.assert_allclose(state.base_position[:2], [-2.0, 1.0])


def test_spawn_reply_lists_joints_and_limits() -> None:
    reply = Simulation(scenario()).add_robot(_request())
    assert reply.accepted and reply.joint_names == ("x", "y", "yaw")
    assert reply.torque_limits == (40.0, 40.0, 15.0)
    assert len(reply.command_key) == 64


def test_robot_spawned_mid_run_does_not_disturb_the_object() -> None:
    undisturbed, spawned = _sliding_sim(), _sliding_sim()
    for step in range(400):
        if step == 200:
            spawned.add_robot(_request(pose=(-8.0, 5.0, 0.0)))
        undisturbed.advance()
        spawned.advance()
    a, b = undisturbed.object_state(), spawned.object_state()
    assert a.pose[0] > 0.1  # it did slide
    np.testing.assert_allclose(b.pose, a.pose, atol=1e-9)
    np.testing.assert_allclose(b.velocity, a.velocity, atol=1e-9)


def test_same_commands_give_bit_identical_trajectories() -> None:
    runs = []
    for _ in range(2):
        sim = _sliding_sim()
        token = sim.add_robot(_request(pose=(-1.0, 0.0, 0.0))).command_key
        for step in range(300):
            sim.apply_command(_command("r1", token, (30.0, np.sin(step / 30.0), 0.5), step))
            sim.advance()
        runs.append(sim.data.qpos.tobytes() + sim.data.qvel.tobytes())
    assert runs[0] == runs[1]


def test_duplicate_robot_id_is_refused() -> None:
    sim = Simulation(scenario())
    sim.add_robot(_request())
    with pytest.raises(SpawnError, match=re.escape("spawn_request.robot_id: robot id 'r1' is already taken")):
        sim.add_robot(_request(pose=(3.0, 3.0, 0.0)))


@pytest.mark.parametrize(
    ("mjcf", "problem"),
    [
        ("<mujoco><worldbody>", "not a valid MJCF"),
        ("<mujoco/>", "needs exactly one root body, found 0"),
        (
            "<mujoco><worldbody><body><joint type='hinge'/><geom size='0.1'/></body></worldbody></mujoco>",
            "needs a freejoint or planar joints",
        ),
        (
            f"<mujoco><worldbody>{LEG}</worldbody></mujoco>",
            "needs one motor per hinge/slide joint: 1 joints, 0 actuators",
        ),
        (
            f"<mujoco><worldbody>{LEG}</worldbody>"
            "<actuator><position name='m' joint='j' ctrlrange='-1 1'/></actuator></mujoco>",
            "'m' must be a motor on a joint",
        ),
        (
            f"<mujoco><worldbody>{LEG}</worldbody><actuator><motor name='m' joint='j'/></actuator></mujoco>",
            "'m' needs a symmetric ctrlrange",
        ),
    ],
)
def test_spawn_with_a_broken_mjcf_is_refused_with_the_reason(mjcf: str, problem: str) -> None:
    sim = Simulation(scenario())
    with pytest.raises(SpawnError, match=problem):
        sim.add_robot(_request(mjcf=mjcf))
    assert sim.robots == {}


def test_refused_spawn_leaves_the_world_as_it_was() -> None:
    sim = _sliding_sim()
    before = sim.data.qpos.copy()
    with pytest.raises(SpawnError):
        sim.add_robot(_request(mjcf="<mujoco/>"))
    np.testing.assert_array_equal(sim.data.qpos, before)


def test_command_signed_with_another_key_is_rejected() -> None:
    sim = Simulation(scenario())
    sim.add_robot(_request())
    with pytest.raises(CommandRejected, match="not signed with the key granted to 'r1'"):
        sim.apply_command(_command("r1", CommandKey.generate().hex(), (40.0, 0.0, 0.0)))
    sim.advance()
    assert sim.robot_state("r1").joint_tau == (0.0, 0.0, 0.0)


def test_command_with_a_changed_payload_under_its_old_mac_is_rejected() -> None:
    sim = Simulation(scenario())
    key = sim.add_robot(_request()).command_key
    genuine = _command("r1", key, (0.0, 0.0, 0.0), step=0)
    changed = dataclasses.replace(genuine, tau=(40.0, 0.0, 0.0))  # the MAC is the genuine one's
    with pytest.raises(CommandRejected, match="not signed with the key"):
        sim.apply_command(changed)
    sim.advance()
    assert sim.robot_state("r1").joint_tau == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("replayed_step", [3, 1])
def test_a_genuine_command_sent_again_for_its_step_or_an_older_one_is_refused_as_a_replay(
    replayed_step: int,
) -> None:
    sim = Simulation(scenario())
    key = sim.add_robot(_request()).command_key
    sent = {step: _command("r1", key, (40.0 if step == 1 else 0.0, 0.0, 0.0), step) for step in range(4)}
    for step in range(4):
        sim.apply_command(sent[step])
        sim.advance()
    with pytest.raises(CommandReplayed, match=f"step {replayed_step} is not after 'r1'.*step 3.*a replay"):
        sim.apply_command(sent[replayed_step])
    sim.advance()
    assert sim.robot_state("r1").joint_tau == (0.0, 0.0, 0.0)  # still the step-3 command


def test_command_for_an_unknown_robot_is_rejected() -> None:
    with pytest.raises(CommandRejected, match="no robot 'r9' in the world"):
        Simulation(scenario()).apply_command(_command("r9", CommandKey.generate().hex(), (0.0,)))


def test_command_with_the_wrong_joint_count_is_rejected() -> None:
    sim = Simulation(scenario())
    token = sim.add_robot(_request()).command_key
    with pytest.raises(CommandRejected, match="'r1' has 3 joints, command has 2"):
        sim.apply_command(_command("r1", token, (1.0, 1.0)))


def test_motor_force_is_clipped_to_the_pushers_limit() -> None:
    sim = Simulation(scenario())
    token = sim.add_robot(_request()).command_key
    sim.apply_command(_command("r1", token, (500.0, -500.0, 0.0)))
    sim.advance()
    np.testing.assert_allclose(sim.robot_state("r1").joint_tau, [40.0, -40.0, 0.0])


def test_removed_robot_leaves_the_world_and_the_rest_keeps_its_state() -> None:
    undisturbed, sim = _sliding_sim(), _sliding_sim()
    sim.add_robot(_request(pose=(-8.0, 5.0, 0.0)))
    for _ in range(100):
        undisturbed.advance()
        sim.advance()
    sim.remove_robot("r1")
    assert "r1" not in sim.robots
    assert mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "r1/base") == -1
    for _ in range(100):
        undisturbed.advance()
        sim.advance()
    np.testing.assert_allclose(sim.object_state().pose, undisturbed.object_state().pose, atol=1e-9)


def test_robots_coming_and_going_leave_nothing_of_theirs_in_the_world_spec() -> None:
    sim = Simulation(scenario())

    def elements() -> list[int]:
        return [len(getattr(sim.spec, k)) for k in ("bodies", "frames", "geoms", "actuators", "sensors")]

    before = elements()
    for i in range(3):
        sim.add_robot(_request(robot_id=f"r{i}"))
        sim.remove_robot(f"r{i}")
    assert elements() == before


def test_a_robot_leaving_keeps_the_others_moving_exactly_as_they_were() -> None:
    sim = _sliding_sim()
    tokens = [sim.add_robot(_request(f"r{i}", pose=(-8.0, 3.0 * i, 0.0))).command_key for i in range(3)]
    for step in range(50):
        for i, token in enumerate(tokens):
            sim.apply_command(_command(f"r{i}", token, (20.0, -10.0 * i, 0.3), step))
        sim.advance()
    before = {rid: sim.robot_state(rid) for rid in ("r0", "r2")}
    sim.remove_robot("r1")
    for rid, state in before.items():
        after = sim.robot_state(rid)
        assert after.joint_q == state.joint_q
        assert after.joint_dq == state.joint_dq


def test_carrying_state_into_a_world_that_does_not_line_up_is_refused() -> None:
    with_robot, without = Simulation(scenario()), Simulation(scenario())
    with_robot.add_robot(_request())
    with pytest.raises(RuntimeError, match="is not the old"):
        carry_state(with_robot.model, with_robot.data, without.model, without.data)


def test_plate_force_reports_the_push_on_the_object() -> None:
    sim = Simulation(scenario(terrain=[{"friction": 2.0, "region": [-20.0, 20.0, -20.0, 20.0]}]))
    # plate front 0.27 m ahead of the centre: touching the -x face at x = -0.4
    token = sim.add_robot(_request(pose=(-0.4 - 0.27 - 0.002, 0.0, 0.0))).command_key
    for step in range(300):
        sim.apply_command(_command("r1", token, (20.0, 0.0, 0.0), step))
        sim.advance()
    state = sim.robot_state("r1")
    # the box sticks (friction 2.0), so the plate feels the whole push minus the chassis' joint damping
    assert state.plate_force[0] == pytest.approx(-20.0, abs=0.5)
    assert abs(state.plate_force[1]) < 0.1


def test_a_body_against_the_object_is_a_touch_and_a_pushing_plate_is_not() -> None:
    sim = Simulation(scenario(terrain=[{"friction": 2.0, "region": [-20.0, 20.0, -20.0, 20.0]}]))
    pushing = sim.add_robot(_request(pose=(-0.4 - 0.27 - 0.002, 0.0, 0.0))).command_key
    # r2 side-on beside the -x face (0.09 m its half width), driven into it: its chassis, not its
    # plate, meets the box
    sideways = sim.add_robot(_request("r2", pose=(-0.4 - 0.09 - 0.002, 0.35, math.pi / 2))).command_key
    for step in range(50):
        sim.apply_command(_command("r1", pushing, (20.0, 0.0, 0.0), step))
        sim.apply_command(_command("r2", sideways, (20.0, 0.0, 0.0), step))  # its x slide: world x
        sim.advance()
    assert np.linalg.norm(sim.robot_state("r1").plate_force) > 5.0  # r1 presses on the box with its plate
    touches = sim.body_touches()
    assert set(touches) == {"r2"} and not touches["r2"].startswith("push_plate")


def test_the_object_and_a_robot_touching_an_obstacle_are_told_apart_and_named_with_the_obstacle() -> None:
    # a wall 0.15 m beyond the box's +y face, a pillar far off: the box is thrown at the wall, a pusher
    # spawned 0.1 m from the pillar is driven into it
    course = [{"shape": "box", "center": [0.0, 0.55], "size": [0.6, 0.2], "yaw": 0.0},
              {"shape": "cylinder", "center": [3.0, -2.0], "radius": 0.3}]  # fmt: skip
    sim = Simulation(scenario(obstacle=course))
    assert sim.obstacle_touches() == {}
    key = sim.add_robot(_request(pose=(3.0 - 0.3 - 0.27 - 0.1, -2.0, 0.0))).command_key
    address = sim.model.jnt_dofadr[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, "object_free")]
    sim.data.qvel[address + 1] = 2.0  # the box slides toward +y (friction stops it after 0.5 m)
    seen: dict[str, int] = {}
    for step in range(200):
        sim.apply_command(_command("r1", key, (30.0, 0.0, 0.0), step))
        sim.advance()
        seen |= sim.obstacle_touches()
    assert seen == {"object": 0, "r1": 1}


def test_a_world_without_obstacles_reports_no_obstacle_touch() -> None:
    sim = Simulation(scenario())
    sim.advance()
    assert sim.obstacle_touches() == {}
