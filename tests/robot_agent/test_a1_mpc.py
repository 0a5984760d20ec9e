"""The 15-state convex MPC: its discretisation, its condensing and the properties of its solutions."""

from __future__ import annotations

import numpy as np
import pytest

from robot_agent.a1.gait import STAND, TROT
from robot_agent.a1.kinematics import RobotModel
from robot_agent.a1.locomotion import Locomotion, stand_command
from robot_agent.a1.mpc import (
    GRAVITY_MPS2,
    ConvexMpc,
    ForceSelection,
    MpcParams,
    continuous_model,
    discretise,
    reaction_state,
)

from helpers import numpy_kernels


@pytest.fixture(scope="module")
def standing():
    model = RobotModel()
    body = model.update(np.array([0, 0, 0.27]), np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3),
                        model.home_q, np.zeros(12))  # fmt: skip
    return body, model.mass_kg


def _hold(body, reaction=(0.0, 0.0), horizon: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """x0 at rest at the measured pose and the reference that keeps it there."""
    x0 = np.zeros(15)
    x0[3:6] = body.com
    x0[12] = -GRAVITY_MPS2
    x0[13:15] = reaction
    return x0, np.tile(x0, (horizon, 1))


def test_zero_order_hold_matches_a_fine_euler_integration(standing) -> None:
    body, mass = standing
    a, b = continuous_model(0.7, body.inertia, body.foot_pos - body.com, mass)
    dt = 0.04
    a_d, b_d = discretise(a, b, dt)
    rng = np.random.default_rng(3)
    x0, u = rng.normal(size=15), rng.normal(scale=20.0, size=12)
    x = x0.copy()
    steps = 40_000
    for _ in range(steps):
        x = x + (dt / steps) * (a @ x + b @ u)
    np.testing.assert_allclose(a_d @ x0 + b_d @ u, x, rtol=1e-4, atol=1e-6)


def test_the_closed_form_zero_order_hold_equals_the_series_exponential_on_random_models(standing) -> None:
    _, mass = standing
    rng = np.random.default_rng(7)
    for _ in range(20):
        root = rng.normal(size=(3, 3))
        inertia = root @ root.T + np.eye(3)  # symmetric positive definite
        a, b = continuous_model(rng.uniform(-np.pi, np.pi), inertia, rng.normal(scale=0.2, size=(4, 3)), mass)
        dt = rng.uniform(0.01, 0.1)
        a_d, b_d = discretise(a, b, dt)
        a_ref, b_ref = numpy_kernels.discretise(a, b, dt)
        np.testing.assert_allclose(a_d, a_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b_d, b_ref, rtol=0, atol=1e-12)


def test_the_zero_order_hold_refuses_a_model_whose_series_does_not_end() -> None:
    a = np.zeros((15, 15))
    a[0, 1] = a[1, 0] = 1.0  # an oscillator: A^3 != 0
    with pytest.raises(ValueError, match="A\\^3 = 0"):
        discretise(a, np.zeros((15, 12)), 0.04)


def test_reaction_states_enter_the_horizontal_velocity_rows() -> None:
    a, _ = continuous_model(0.0, np.eye(3), np.zeros((4, 3)), 10.0)
    x = np.zeros(15)
    x[13:15] = reaction_state(np.array([15.0, -5.0]), 10.0)  # pushing the object +x, -y
    np.testing.assert_allclose((a @ x)[9:11], [-1.5, 0.5])  # the robot is pushed back


def _explicit_qp(mpc: ConvexMpc, a_d: np.ndarray, b_d: np.ndarray, x0: np.ndarray, x_ref: np.ndarray):
    """H and g of eq. 32 from the stacked prediction matrices A_qp (15N, 15) and B_qp (15N, 12N)."""
    n = mpc.params.horizon
    a_qp = np.vstack([np.linalg.matrix_power(a_d, i + 1) for i in range(n)])
    b_qp = np.zeros((15 * n, 12 * n))
    for i in range(n):
        for j in range(i + 1):
            b_qp[15 * i : 15 * i + 15, 12 * j : 12 * j + 12] = np.linalg.matrix_power(a_d, i - j) @ b_d
    s = np.tile(np.r_[mpc.params.weights, 0.0, 0.0, 0.0], n)
    h = 2 * (b_qp.T @ (s[:, None] * b_qp) + mpc.params.alpha * np.eye(12 * n))
    return h, 2 * b_qp.T @ (s * (a_qp @ x0 - x_ref.reshape(-1)))


@pytest.mark.parametrize("gait", [STAND, TROT])
def test_condensed_qp_equals_the_explicit_prediction_matrices(standing, gait) -> None:
    body, mass = standing
    mpc = ConvexMpc()
    n = mpc.params.horizon
    a, b = continuous_model(0.3, body.inertia, body.foot_pos - body.com, mass)
    a_d, b_d = discretise(a, b, mpc.params.dt_s)
    rng = np.random.default_rng(0)
    x0, x_ref = rng.normal(size=15), rng.normal(size=(n, 15))
    contact = gait.horizon(0.17, mpc.params.dt_s, n)
    kept = np.repeat(contact.reshape(-1), 3)  # the stance feet's forces
    h_full, g_full = _explicit_qp(mpc, a_d, b_d, x0, x_ref)
    h, g = mpc.condensed(a_d, b_d, x0, x_ref, ForceSelection.of(contact))
    np.testing.assert_allclose(h, h_full[np.ix_(kept, kept)], atol=1e-12)
    np.testing.assert_allclose(g, g_full[kept], atol=1e-10)


def test_condensing_refuses_a_model_whose_powers_do_not_end() -> None:
    mpc = ConvexMpc()
    rotation = np.eye(15)
    rotation[:2, :2] = ((0.0, -1.0), (1.0, 0.0))  # A_d - I is not nilpotent
    n = mpc.params.horizon
    with pytest.raises(ValueError, match="nilpotent"):
        mpc.condensed(rotation, np.ones((15, 12)), np.zeros(15), np.zeros((n, 15)),
                      ForceSelection.of(np.ones((n, 4), bool)))  # fmt: skip


def test_standing_still_the_feet_carry_the_weight(standing) -> None:
    body, mass = standing
    x0, x_ref = _hold(body)
    solution = ConvexMpc().solve(x0, x_ref, STAND.horizon(0.0, 0.04, 10), body.foot_pos - body.com,
                                 body.inertia, mass)  # fmt: skip
    assert solution.status == "PROXQP_SOLVED"
    net = solution.forces[0].sum(axis=0)
    assert net[2] == pytest.approx(mass * GRAVITY_MPS2, rel=0.02)
    np.testing.assert_allclose(net[:2], 0.0, atol=0.2)


def test_the_locomotions_reference_has_gravity_pull_down_so_a_standing_robots_feet_carry_its_weight(
    standing,
) -> None:
    body, mass = standing
    locomotion = Locomotion(mass, np.zeros(12))
    locomotion.update(body, RobotModel().home_q, np.zeros(12), stand_command(body.position, 0.0), 0.002)
    net = locomotion.last_solution.forces[0].sum(axis=0)
    assert net[2] == pytest.approx(mass * GRAVITY_MPS2, rel=0.02)
    np.testing.assert_allclose(net[:2], 0.0, atol=0.2)


@pytest.mark.parametrize("push", [np.array([15.0, 0.0]), np.array([-6.0, 10.0])])
def test_the_feet_balance_a_known_reaction_force(standing, push: np.ndarray) -> None:
    body, mass = standing
    x0, x_ref = _hold(body, reaction_state(push, mass))
    mpc = ConvexMpc()
    forces = mpc.solve(x0, x_ref, STAND.horizon(0.0, 0.04, 10), body.foot_pos - body.com, body.inertia,
                       mass).forces  # fmt: skip
    # the ground pushes the robot forward with what the object pushes it back; only near the horizon's end,
    # where a force moves the predicted state little, does the force weight alpha trade some of it off
    np.testing.assert_allclose(forces.sum(axis=1)[:5, :2], np.tile(push, (5, 1)), atol=0.1)


def test_swing_feet_get_exactly_zero_force(standing) -> None:
    body, mass = standing
    x0, x_ref = _hold(body, reaction_state(np.array([10.0, 0.0]), mass))
    x_ref[:, 9] = 0.3  # and walk forward
    contact = TROT.horizon(0.17, 0.04, 10)
    assert not contact.all()
    forces = ConvexMpc().solve(x0, x_ref, contact, body.foot_pos - body.com, body.inertia, mass).forces
    assert np.all(forces[~contact] == 0.0)
    assert np.all(forces[contact][:, 2] > 0.0)


def _in_yaw_frame(forces: np.ndarray, yaw: float) -> np.ndarray:
    """(k, 3) world forces as (forward, lateral, up) in the frame turned by ``yaw``."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack(
        [c * forces[:, 0] + s * forces[:, 1], -s * forces[:, 0] + c * forces[:, 1], forces[:, 2]], 1
    )


@pytest.mark.parametrize("mu", [0.3, 0.6])
def test_every_solution_stays_inside_the_friction_cone_and_force_bounds(standing, mu: float) -> None:
    body, mass = standing
    params = MpcParams()
    mpc = ConvexMpc(params)
    mpc.set_friction(mu)
    rng = np.random.default_rng(7)
    tol = 1e-3
    share, lateral = params.forward_share, np.sqrt(1.0 - params.forward_share**2)
    for trial in range(30):
        x0, x_ref = _hold(body, reaction_state(rng.normal(scale=20.0, size=2), mass))
        x0[0:3] += rng.normal(scale=0.1, size=3)
        x0[6:12] += rng.normal(scale=0.5, size=6)
        x_ref[:, 9:11] = rng.normal(scale=1.0, size=2)  # demanding: the rectangle must bind
        gait = TROT if trial % 2 else STAND
        contact = gait.horizon(rng.uniform(0, 1), 0.04, 10)
        forces = mpc.solve(x0, x_ref, contact, body.foot_pos - body.com, body.inertia, mass).forces
        f = _in_yaw_frame(forces[contact], x0[2])  # (k, 3)
        assert np.all(np.abs(f[:, 0]) <= share * mu * f[:, 2] + tol)
        assert np.all(np.abs(f[:, 1]) <= lateral * mu * f[:, 2] + tol)
        assert np.all(np.hypot(f[:, 0], f[:, 1]) <= mu * f[:, 2] + tol)  # the cone itself, in any frame
        assert np.all((f[:, 2] >= params.f_min_n - tol) & (f[:, 2] <= params.f_max_n + tol))


def test_a_higher_friction_lets_the_feet_balance_a_larger_push(standing) -> None:
    body, mass = standing
    mpc = ConvexMpc(MpcParams(mu=0.3))
    x0, x_ref = _hold(body, reaction_state(np.array([60.0, 0.0]), mass))  # more than 0.27 m g
    contact = STAND.horizon(0.0, 0.04, 10)
    low = mpc.solve(x0, x_ref, contact, body.foot_pos - body.com, body.inertia, mass).forces[0].sum(axis=0)
    mpc.set_friction(0.6)
    high = mpc.solve(x0, x_ref, contact, body.foot_pos - body.com, body.inertia, mass).forces[0].sum(axis=0)
    assert low[0] == pytest.approx(0.9 * 0.3 * low[2], rel=1e-3)  # the forward bound binds
    assert high[0] == pytest.approx(60.0, abs=0.5)
    with pytest.raises(ValueError, match="mu"):
        mpc.set_friction(0.0)


def test_mpc_parameters_are_validated_with_the_fields_name() -> None:
    with pytest.raises(ValueError, match="horizon"):
        MpcParams(horizon=0)
    with pytest.raises(ValueError, match="weights"):
        MpcParams(weights=(1.0,) * 11)
    with pytest.raises(ValueError, match="forward_share"):
        MpcParams(forward_share=1.0)
    with pytest.raises(ValueError, match="f_min_n"):
        MpcParams(f_min_n=200.0)
