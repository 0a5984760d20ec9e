"""The agent's own MuJoCo model: foot Jacobians and the whole-body inertia it hands to the MPC."""

from __future__ import annotations

import numpy as np

from robot_agent.a1.kinematics import RobotModel, rpy_from_rotation


def _state(model: RobotModel, q: np.ndarray, quat=(1.0, 0.0, 0.0, 0.0)):
    return model.update(
        np.array([0.3, -0.2, 0.27]), np.array(quat), np.zeros(3), np.zeros(3), q, np.zeros(12)
    )


def test_foot_jacobians_match_finite_differences() -> None:
    model = RobotModel()
    rng = np.random.default_rng(1)
    q = model.home_q + rng.uniform(-0.3, 0.3, 12)
    quat = np.array([0.98, 0.05, -0.1, 0.15])
    quat /= np.linalg.norm(quat)
    base = _state(model, q, quat)
    eps = 1e-6
    for j in range(12):
        dq = np.zeros(12)
        dq[j] = eps
        moved = _state(model, q + dq, quat)
        leg, col = divmod(j, 3)
        np.testing.assert_allclose(
            (moved.foot_pos[leg] - base.foot_pos[leg]) / eps, base.leg_jac[leg][:, col], atol=1e-5
        )


def test_whole_body_inertia_is_the_parallel_axis_sum_of_the_links() -> None:
    model = RobotModel()
    state = _state(model, model.home_q + 0.2)
    m, d = model.model, model.data
    total = np.zeros((3, 3))
    for b in range(1, m.nbody):
        rot = d.ximat[b].reshape(3, 3)
        r = d.xipos[b] - state.com
        total += rot @ np.diag(m.body_inertia[b]) @ rot.T + m.body_mass[b] * (
            r @ r * np.eye(3) - np.outer(r, r)
        )
    np.testing.assert_allclose(state.inertia, total, rtol=1e-9, atol=1e-12)
    com = sum(m.body_mass[b] * d.xipos[b] for b in range(1, m.nbody)) / model.mass_kg
    np.testing.assert_allclose(state.com, com, atol=1e-12)


def test_angular_velocity_is_reported_in_world_axes() -> None:
    model = RobotModel()
    quat = np.array([np.cos(0.4), 0.0, 0.0, np.sin(0.4)])  # yaw 0.8
    state = model.update(
        np.zeros(3), quat, np.zeros(3), np.array([1.0, 0.0, 0.0]), model.home_q, np.zeros(12)
    )
    np.testing.assert_allclose(state.ang_vel, [np.cos(0.8), np.sin(0.8), 0.0], atol=1e-12)
    np.testing.assert_allclose(state.rpy, [0.0, 0.0, 0.8], atol=1e-12)
    np.testing.assert_allclose(rpy_from_rotation(state.rotation), state.rpy)


def test_foot_velocities_are_the_time_derivative_of_the_foot_positions() -> None:
    model = RobotModel()
    rng = np.random.default_rng(2)
    q, dq = model.home_q + rng.uniform(-0.3, 0.3, 12), rng.normal(size=12)
    quat = np.array([0.97, 0.1, -0.05, 0.2])
    quat /= np.linalg.norm(quat)
    pos, lin_vel = np.array([0.1, 0.2, 0.27]), np.array([0.3, -0.2, 0.1])
    body = model.update(pos, quat, lin_vel, np.zeros(3), q, dq)
    eps = 1e-7
    moved = model.update(pos + eps * lin_vel, quat, lin_vel, np.zeros(3), q + eps * dq, dq)
    np.testing.assert_allclose(body.foot_vel, (moved.foot_pos - body.foot_pos) / eps, atol=1e-6)
    # each leg's block is its own joints' columns of the whole Jacobian: v_i = J_i dq_i + the trunk's part
    trunk_only = model.update(pos, quat, lin_vel, np.zeros(3), q, np.zeros(12))
    legs = np.einsum("lij,lj->li", body.leg_jac, dq.reshape(4, 3))
    np.testing.assert_allclose(body.foot_vel, trunk_only.foot_vel + legs, atol=1e-12)


def test_the_plain_float_readout_equals_the_matrix_forms_on_random_states() -> None:
    """rpy, R omega_b and each leg's Jacobian block (nine floats, a flat index) are the matrix forms."""
    model = RobotModel()
    rng = np.random.default_rng(4)
    for _ in range(20):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        omega_body = rng.normal(size=3)
        q, dq = model.home_q + rng.uniform(-0.3, 0.3, 12), rng.normal(size=12)
        body = model.update(rng.normal(size=3), quat, rng.normal(size=3), omega_body, q, dq)
        roll, pitch, yaw = body.rpy
        rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        ry = np.array([[np.cos(pitch), 0, np.sin(pitch)], [0, 1, 0], [-np.sin(pitch), 0, np.cos(pitch)]])
        rx = np.array([[1, 0, 0], [0, np.cos(roll), -np.sin(roll)], [0, np.sin(roll), np.cos(roll)]])
        np.testing.assert_allclose(rz @ ry @ rx, body.rotation, rtol=0, atol=1e-12)  # Z-Y-X
        np.testing.assert_allclose(body.ang_vel, body.rotation @ omega_body, rtol=0, atol=1e-12)
        for leg in range(4):
            block = model._jac[3 * leg : 3 * leg + 3, 6 + 3 * leg : 9 + 3 * leg]
            np.testing.assert_array_equal(body.leg_jac[leg], block)
