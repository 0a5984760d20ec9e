"""leg_command: each leg's torques come from that leg's Jacobian and force, on that leg's joint indices, and
its joints' damping is compensated where the agent's world says."""

from __future__ import annotations

import numpy as np
import pytest

from protocol.messages import SpawnRequest
from quadteam.bench.mpc import START, flat_world
from robot_agent.a1.behaviour import A1Behaviour
from robot_agent.a1.description import a1_mjcf
from robot_agent.a1.leg_control import DampingReference, LegGains, leg_command, planted_foot_velocity

from helpers import numpy_kernels

RNG = np.random.default_rng(3)


def _legs():
    """Four distinct, well-conditioned leg Jacobians and distinct per-leg states."""
    jac = np.stack(
        [np.eye(3) * (1.0 + 0.3 * i) + 0.1 * RNG.normal(size=(3, 3)) for i in range(4)]
    )  # (4, 3, 3)
    return dict(
        foot_pos=RNG.normal(size=(4, 3)),
        foot_vel=0.1 * RNG.normal(size=(4, 3)),
        leg_jac=jac,
        leg_bias=RNG.normal(size=(4, 3)),
        joint_q=RNG.normal(size=12),
        joint_dq=RNG.normal(size=12),
        joint_damping=np.full(12, 2.0),
        planted_vel=0.3 * RNG.normal(size=(4, 3)),
    )


COMMANDED = LegGains(damping_at=DampingReference.COMMANDED)


def test_each_stance_leg_applies_its_own_force_through_its_own_jacobian() -> None:
    legs = _legs()
    forces = np.array([[1.0, 2.0, 30.0], [-3.0, 0.5, 40.0], [4.0, -1.0, 50.0], [0.0, 2.5, 60.0]])
    stance = np.ones(4, bool)
    for gains in (LegGains(), COMMANDED):
        cmd = leg_command(stance, forces, legs["foot_pos"], legs["foot_vel"], legs["foot_pos"],
                          np.zeros((4, 3)), legs["planted_vel"], legs["leg_jac"], legs["leg_bias"],
                          legs["joint_q"], legs["joint_dq"], legs["joint_damping"], gains)  # fmt: skip
        for leg in range(4):
            joints = slice(3 * leg, 3 * leg + 3)  # FR 0-2, FL 3-5, RR 6-8, RL 9-11
            # the passive damping is compensated at the measured joint velocity, or at the one that moves
            # the planted foot as commanded
            dq_ref = (legs["joint_dq"][joints] if gains.damping_at is DampingReference.MEASURED
                      else np.linalg.solve(legs["leg_jac"][leg], legs["planted_vel"][leg]))  # fmt: skip
            expected = (legs["leg_jac"][leg].T @ -forces[leg] + legs["leg_bias"][leg]
                        + legs["joint_damping"][joints] * dq_ref)  # fmt: skip
            np.testing.assert_allclose(cmd.tau[joints], expected, atol=1e-12)
        np.testing.assert_array_equal(cmd.q, legs["joint_q"])
        np.testing.assert_array_equal(cmd.dq, 0.0)
        np.testing.assert_array_equal(cmd.kp, 0.0)


def test_commanded_damping_feeds_back_no_measured_joint_velocity_into_a_stance_legs_torque() -> None:
    legs = _legs()
    stance = np.ones(4, bool)
    forces = RNG.normal(scale=30.0, size=(4, 3))
    taus = [leg_command(stance, forces, legs["foot_pos"], legs["foot_vel"], legs["foot_pos"],
                        np.zeros((4, 3)), legs["planted_vel"], legs["leg_jac"], legs["leg_bias"],
                        legs["joint_q"], dq, legs["joint_damping"], COMMANDED).tau
            for dq in (legs["joint_dq"], legs["joint_dq"] + RNG.normal(scale=5.0, size=12))]  # fmt: skip
    np.testing.assert_array_equal(taus[0], taus[1])


def test_a_planted_foot_moves_against_the_commanded_trunk_motion_relative_to_the_trunk() -> None:
    base = np.array([1.0, 2.0, 0.27])
    feet = base + np.array([[0.2, -0.1, -0.27], [0.2, 0.1, -0.27], [-0.2, -0.1, -0.27], [-0.2, 0.1, -0.27]])
    velocity, yaw_rate = np.array([0.3, -0.1]), 0.5
    planted = np.array(planted_foot_velocity(feet, base, velocity, yaw_rate))
    trunk_at_foot = np.array([*velocity, 0.0]) + np.cross([0.0, 0.0, yaw_rate], feet - base)
    np.testing.assert_allclose(planted, -trunk_at_foot, atol=1e-15)


def test_a_swing_leg_is_pulled_to_its_target_by_the_cartesian_pd_and_a_stance_leg_is_not() -> None:
    legs = _legs()
    gains = LegGains()
    stance = np.array([True, False, True, False])
    target = legs["foot_pos"] + np.array([0.01, -0.02, 0.03])  # 1-3 cm off
    vel_des = np.array([0.2, 0.0, -0.1])
    cmd = leg_command(stance, np.zeros((4, 3)), legs["foot_pos"], legs["foot_vel"], target,
                      np.tile(vel_des, (4, 1)), legs["planted_vel"], legs["leg_jac"], legs["leg_bias"],
                      legs["joint_q"], legs["joint_dq"], legs["joint_damping"], gains)  # fmt: skip
    for leg in range(4):
        joints = slice(3 * leg, 3 * leg + 3)
        passive = legs["leg_bias"][leg] + legs["joint_damping"][joints] * legs["joint_dq"][joints]
        if stance[leg]:
            np.testing.assert_allclose(cmd.tau[joints], passive, atol=1e-12)
            continue
        f = np.array(gains.swing_kp) * (target[leg] - legs["foot_pos"][leg]) + np.array(gains.swing_kd) * (
            vel_des - legs["foot_vel"][leg]
        )
        np.testing.assert_allclose(cmd.tau[joints], legs["leg_jac"][leg].T @ f + passive, atol=1e-12)
        # the swing gains are a stiff spring: 3 cm up is more than 10 N up, whatever the Jacobian
        assert f[2] > 10.0
        # the motor's damping tracks the joint velocity that moves this foot at v_des
        v_base = legs["foot_vel"][leg] - legs["leg_jac"][leg] @ legs["joint_dq"][joints]
        np.testing.assert_allclose(legs["leg_jac"][leg] @ cmd.dq[joints] + v_base, vel_des, atol=1e-9)
        assert np.all(cmd.kd[joints] == gains.swing_joint_kd)


@pytest.mark.parametrize("stance", [(True, True, True, True), (True, False, False, True), (False,) * 4,
                                    (False, True, True, True)])  # fmt: skip
@pytest.mark.parametrize("damping_at", list(DampingReference))
def test_the_plain_float_leg_command_equals_the_numpy_array_form_on_random_legs(stance, damping_at) -> None:
    gains = LegGains(swing_kp=(500.0, 600.0, 700.0), swing_kd=(8.0, 10.0, 12.0), stance_joint_kd=0.2,
                     damping_at=damping_at)  # fmt: skip
    stance = np.array(stance)
    for _ in range(20):
        legs = _legs()
        forces, target, vel_des = RNG.normal(scale=40.0, size=(3, 4, 3))
        args = (stance, forces, legs["foot_pos"], legs["foot_vel"], target, vel_des, legs["planted_vel"],
                legs["leg_jac"], legs["leg_bias"])  # fmt: skip
        dq, damping = legs["joint_dq"], legs["joint_damping"]
        cmd = leg_command(*args, legs["joint_q"], dq, damping, gains)
        tau, dq_des, kd = numpy_kernels.leg_command(*args, dq, damping, gains)
        np.testing.assert_allclose(cmd.tau, tau, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(cmd.dq, dq_des, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(cmd.kd, kd)


def test_an_a1_compensates_at_the_measured_velocity_in_lockstep_and_at_the_commanded_in_real_time() -> None:
    sim = flat_world()
    request = SpawnRequest(robot_id="r1", kind="a1", mjcf=a1_mjcf(), initial_pose=START, at_step=0)
    reply = sim.add_robot(request)
    for lockstep, expected in ((True, DampingReference.MEASURED), (False, DampingReference.COMMANDED)):
        behaviour = A1Behaviour(sim.world_info(lockstep=lockstep), reply)
        assert behaviour.controller.locomotion.params.legs.damping_at is expected
