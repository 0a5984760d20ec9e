"""Level 1: the adaptive law's stability (eq. 17-19) in a pure-numpy closed loop, projection, baselines."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coordinator.adaptive import (
    AdaptiveController,
    AdaptiveGains,
    ParameterBounds,
    PDController,
    composite_error,
    coulomb_layers,
    friction_velocity,
    saturated_error,
)
from coordinator.object_model import (
    coriolis_matrix,
    friction_regressor,
    inertia_matrix,
    true_parameters,
)
from protocol.errors import FieldError
from protocol.scenario import TrajectorySpec
from protocol.trajectory import Trajectory, TrajectorySample

THETA = true_parameters(6.0, (0.2, -0.1), 0.8)
VISCOUS = np.array([0.0, 4.0, 0.0, 1.5, 0.0, 0.0])  # Psi: viscous force and torque only (see below)
GAINS = AdaptiveGains(lambda_per_s=1.5, k_d=(20.0, 20.0, 8.0), gamma_theta=(2.0, 0.5, 0.5, 0.5),
                      gamma_psi=(1.0, 2.0, 1.0, 1.0, 1.0, 1.0), dead_zone=0.0)  # fmt: skip
TRAJECTORY = Trajectory.from_spec(TrajectorySpec(kind="figure8", times_s=(0.0, 12.0), center=(0.0, 0.0),
                                                 amplitude=(1.0, 0.5), yaw="tangent"))  # fmt: skip


RATE_STEP_S = 1e-6
"""the step over which ``AdaptiveController.step`` is differenced into the estimates' rates"""


def _derivative(t: float, x: np.ndarray) -> np.ndarray:
    """The closed loop in continuous time: the true object (eq. 5) under ``AdaptiveController.step``.

    x = [q (3), qd (3), Theta_hat (4), Psi_hat (6)]. The wrench is the controller's (eq. 14); the estimates'
    rates (eq. 15-16) are its own explicit Euler step over ``RATE_STEP_S``, divided by that step (exact: the
    step is linear in dt away from the bounds and the dead zone, which GAINS sets to 0). The true friction is
    viscous, f_k = B qd.
    """
    q, qd = x[:3], x[3:6]
    controller = AdaptiveController(GAINS, theta_hat=x[6:10].copy(), psi_hat=x[10:16].copy())
    theta_hat, psi_hat = controller.theta_hat.copy(), controller.psi_hat.copy()
    out = controller.step(q, qd, TRAJECTORY.sample(t), RATE_STEP_S)
    f_k = friction_regressor(q, qd) @ VISCOUS
    qdd = np.linalg.solve(inertia_matrix(THETA, q), out.wrench - coriolis_matrix(THETA, q, qd) @ qd - f_k)
    return np.concatenate([qd, qdd, (out.theta_hat - theta_hat) / RATE_STEP_S,
                           (out.psi_hat - psi_hat) / RATE_STEP_S])  # fmt: skip


def _lyapunov(t: float, x: np.ndarray) -> float:
    """V of eq. 17."""
    q, qd = x[:3], x[3:6]
    s, _, _ = composite_error(q, qd, TRAJECTORY.sample(t), GAINS.lambda_per_s, GAINS.error_limit)
    theta_err, psi_err = x[6:10] - THETA, x[10:16] - VISCOUS
    return 0.5 * float(s @ inertia_matrix(THETA, q) @ s + theta_err @ (theta_err / GAINS.gamma_theta)
                       + psi_err @ (psi_err / GAINS.gamma_psi))  # fmt: skip


def _simulate(seconds: float, dt: float = 2e-3) -> tuple[list[float], list[float]]:
    x = np.concatenate([[0.3, -0.2, 0.4], np.zeros(3), [2.0, 0.0, 0.0, 0.2], np.zeros(6)])
    values, errors = [], []
    for k in range(round(seconds / dt)):
        t = k * dt
        values.append(_lyapunov(t, x))
        errors.append(float(np.linalg.norm(x[:2] - TRAJECTORY.sample(t).q[:2])))
        k1 = _derivative(t, x)
        k2 = _derivative(t + dt / 2, x + dt / 2 * k1)
        k3 = _derivative(t + dt / 2, x + dt / 2 * k2)
        k4 = _derivative(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return values, errors


@pytest.fixture(scope="module")
def continuous_loop() -> tuple[list[float], list[float]]:
    """V and the position error over 20 s of the continuous closed loop (2 ms steps), shared by the tests
    that read it: it takes seconds."""
    return _simulate(20.0)


@pytest.mark.slow
def test_lyapunov_function_never_increases_in_closed_loop(continuous_loop) -> None:
    values = continuous_loop[0][: round(12.0 / 2e-3)]  # the first 12 s
    increases = np.diff(values)
    assert increases.max() <= 1e-9 * max(values)
    assert values[-1] < 0.5 * values[0]


@pytest.mark.slow
def test_tracking_error_converges(continuous_loop) -> None:
    errors = continuous_loop[1]
    assert errors[0] > 0.3
    assert max(errors[-500:]) < 0.02


def _discrete_loop(controller, seconds: float, theta: np.ndarray, coulomb_n: float, bounds_check=None):
    """Euler closed loop at 100 Hz of the true object with Coulomb friction; returns the final error."""
    dt, sub = 0.01, 10
    q, qd = np.array([0.2, 0.1, 0.1]), np.zeros(3)
    for k in range(round(seconds / dt)):
        out = controller.step(q, qd, TRAJECTORY.sample(k * dt), dt)
        if bounds_check is not None:
            bounds_check(out)
        for _ in range(sub):
            friction = coulomb_n * friction_regressor(q, qd)[:, 0]
            qdd = np.linalg.solve(
                inertia_matrix(theta, q), out.wrench - coriolis_matrix(theta, q, qd) @ qd - friction
            )
            qd = qd + dt / sub * qdd
            q = q + dt / sub * qd
    final = TRAJECTORY.sample(seconds)
    return float(np.linalg.norm(q[:2] - final.q[:2])), abs(math.remainder(q[2] - final.q[2], 2 * math.pi))


def test_estimates_stay_inside_their_bounds() -> None:
    bounds = ParameterBounds(theta_lo=(3.0, -0.5, -0.5, 0.3), theta_hi=(4.0, 0.5, 0.5, 0.6),
                             psi_lo=(0.0, 0.0, 0.0, 0.0, -1.0, -1.0),
                             psi_hi=(5.0, 1.0, 1.0, 1.0, 1.0, 1.0))  # fmt: skip
    controller = AdaptiveController(AdaptiveGains(gamma_theta=(50.0, 50.0, 50.0, 50.0)), bounds)

    def check(out) -> None:
        assert np.all(out.theta_hat >= np.array(bounds.theta_lo) - 1e-12)
        assert np.all(out.theta_hat <= np.array(bounds.theta_hi) + 1e-12)
        assert np.all(out.psi_hat >= np.array(bounds.psi_lo) - 1e-12)
        assert np.all(out.psi_hat <= np.array(bounds.psi_hi) + 1e-12)

    _discrete_loop(controller, 6.0, true_parameters(9.0, (0.3, 0.0), 1.0), coulomb_n=20.0, bounds_check=check)


def test_adaptive_law_beats_pd_against_unknown_coulomb_friction() -> None:
    theta = true_parameters(8.0, (0.25, -0.1), 1.0)
    adaptive = _discrete_loop(AdaptiveController(), 16.0, theta, coulomb_n=25.0)
    pd = _discrete_loop(PDController(), 16.0, theta, coulomb_n=25.0)
    assert adaptive[0] < 0.05 and adaptive[1] < 0.05
    assert pd[0] > 3 * adaptive[0]


def test_no_adaptation_inside_the_dead_zone() -> None:
    controller = AdaptiveController(AdaptiveGains(dead_zone=0.1))
    before = controller.theta_hat.copy()
    sample = TrajectorySample(np.zeros(3), np.zeros(3), np.zeros(3))
    controller.step(np.array([0.01, 0.0, 0.0]), np.zeros(3), sample, 0.01)
    np.testing.assert_array_equal(controller.theta_hat, before)


def test_pd_baseline_is_minus_kd_s() -> None:
    sample = TrajectorySample(np.zeros(3), np.zeros(3), np.zeros(3))
    gains = AdaptiveGains(lambda_per_s=2.0, k_d=(10.0, 10.0, 5.0), error_limit=(0.01, 0.01))  # not its s
    out = PDController(gains).step(
        np.array([0.1, -0.2, 0.05]), np.array([0.0, 0.1, 0.0]), sample, 0.01)  # fmt: skip
    np.testing.assert_allclose(out.wrench, [-10 * 0.2, -10 * (0.1 - 0.4), -5 * 0.1])


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"lambda_per_s": 0.0}, "lambda_per_s"), ({"k_d": (1.0, -1.0, 1.0)}, "k_d"),
    ({"gamma_theta": (1.0, 1.0, 1.0)}, "gamma_theta"), ({"dead_zone": math.nan}, "dead_zone"),
])  # fmt: skip
def test_invalid_gains_are_refused_naming_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(FieldError) as caught:
        AdaptiveGains(**kwargs)
    assert caught.value.field == field


def _step_loop(
    controller: AdaptiveController, seconds: float, deficit=None, told: bool = True, dt: float = 1e-3
):
    """The true friction-free object (eq. 5) driven by ``AdaptiveController.step`` itself at ``dt``.

    ``deficit(wrench)`` (optional) returns delta, the part of the asked wrench the team does not deliver;
    the plant gets ``wrench - delta`` and the controller hears of delta at its next step, as from the planner
    (``told=False``: it never hears, a law blind to the deficit).
    Returns V of eq. 17 on eps (with the controller's own s_delta) at every step, and the final state.
    """
    q, qd = np.array([0.3, -0.2, 0.4]), np.zeros(3)
    psi_true = np.zeros(6)
    delta = np.zeros(3)
    values = []
    for k in range(round(seconds / dt)):
        desired = TRAJECTORY.sample(k * dt)
        out = controller.step(q, qd, desired, dt, delta if told else None)
        theta_err, psi_err = out.theta_hat - THETA, out.psi_hat - psi_true
        eps = out.adaptation_error
        values.append(0.5 * float(eps @ inertia_matrix(THETA, q) @ eps
                                  + theta_err @ (theta_err / GAINS.gamma_theta)
                                  + psi_err @ (psi_err / GAINS.gamma_psi)))  # fmt: skip
        delta = np.zeros(3) if deficit is None else deficit(out.wrench)
        qdd = np.linalg.solve(
            inertia_matrix(THETA, q), out.wrench - delta - coriolis_matrix(THETA, q, qd) @ qd
        )
        qd = qd + dt * qdd
        q = q + dt * qd
    return np.array(values), q, controller


def test_lyapunov_function_of_the_controllers_own_step_never_increases() -> None:
    values, q, _ = _step_loop(AdaptiveController(GAINS), 8.0)
    # explicit Euler at 1 ms: V may rise by rounding of the discretisation only
    assert np.diff(values).max() <= 1e-4 * values[0]
    assert values[-1] < 0.5 * values[0]
    assert np.linalg.norm(q[:2] - TRAJECTORY.sample(8.0).q[:2]) < 0.1


@pytest.mark.slow
def test_lyapunov_function_on_the_augmented_error_never_increases_when_forces_fall_short() -> None:
    """Half of every force along world y never arrives: V on eps still never increases, V on s does."""

    def half_y(wrench: np.ndarray) -> np.ndarray:
        return np.array([0.0, 0.5 * wrench[1], 0.0])

    told, _, _ = _step_loop(AdaptiveController(GAINS), 8.0, deficit=half_y)
    blind, _, _ = _step_loop(AdaptiveController(GAINS), 8.0, deficit=half_y, told=False)
    assert np.diff(told).max() <= 1e-4 * told[0]  # V' = -eps^T K_D eps, whatever delta is
    assert np.diff(blind).max() > 1e-4 * blind[0]  # unaware of delta, V' = -s^T K_D s - s^T delta rises


def test_mass_estimate_moves_toward_the_truth_on_an_accelerating_path() -> None:
    controller = AdaptiveController(GAINS)
    start = float(controller.theta_hat[0])
    _step_loop(controller, 8.0)
    assert abs(controller.theta_hat[0] - THETA[0]) < 0.5 * abs(start - THETA[0])


def _held_at_rest(
    controller: AdaptiveController, desired_at, delivered, seconds: float, capacity=None, dt: float = 0.01
):
    """The object held still by static friction at the origin while the law asks for ``desired_at(t)``; the
    team gives ``delivered(wrench)`` and the law hears of the rest as the deficit. Returns the final Psi and
    the friction force (N, along x) the estimates then ask for."""
    q, qd, delta = np.zeros(3), np.zeros(3), np.zeros(3)
    for k in range(round(seconds / dt)):
        out = controller.step(q, qd, desired_at(k * dt), dt, delta, None, capacity)
        delta = out.wrench - delivered(out.wrench)
    gains = controller.gains
    _, qd_r, _ = composite_error(q, qd, desired_at(seconds), gains.lambda_per_s, gains.error_limit)
    y_psi = friction_regressor(q, friction_velocity(qd, qd_r), (0.0, 0.0), *coulomb_layers(qd))
    asked = y_psi @ controller.psi_hat
    return controller.psi_hat, float(asked[0])


def test_a_stalled_object_raises_the_friction_estimate_no_higher_than_the_team_can_push() -> None:
    # heavy_join before a third robot joins: two robots give at most 72 N, friction holds up to 88 N, and the
    # path runs away at 0.1 m/s; the object never moves: beyond 72 N no push of theirs can test the estimates
    def away(t: float) -> TrajectorySample:
        return TrajectorySample(np.array([0.1 * t, 0.0, 0.0]), np.array([0.1, 0.0, 0.0]), np.zeros(3))

    def two_robots(wrench: np.ndarray) -> np.ndarray:
        return np.array([min(max(wrench[0], 0.0), 72.0), 0.0, 0.0])

    strongest = np.array([[36.0, 0.0]] * 2)
    _, friction_n = _held_at_rest(AdaptiveController(), away, two_robots, 20.0, strongest)
    # the estimates stop there (the viscous term's share still grows with the reference velocity)
    assert friction_n == pytest.approx(72.0, rel=0.15)  # unbounded: 1,286 N of Coulomb term alone
    # a team that could push harder than it does learns on: the estimates climb past what it gives
    _, friction_n = _held_at_rest(AdaptiveController(), away, two_robots, 20.0, 2 * strongest)
    assert friction_n > 100.0


def test_friction_estimates_do_not_fall_while_the_object_rests_past_its_target() -> None:
    # stopped 0.3 m past the target: the law asks for a pull no robot can give; the object rests, which says
    # nothing against the friction learnt while it slid
    def target(t: float) -> TrajectorySample:
        return TrajectorySample(np.array([-0.3, 0.0, 0.0]), np.zeros(3), np.zeros(3))

    def pushers(wrench: np.ndarray) -> np.ndarray:
        return np.array([max(wrench[0], 0.0), 0.0, 0.0])

    learnt = np.array([50.0, 5.0, 0.0, 0.0, 0.0, 0.0])
    psi, _ = _held_at_rest(AdaptiveController(psi_hat=learnt.copy()), target, pushers, 10.0)
    assert psi[0] >= learnt[0] - 1e-9 and psi[1] >= learnt[1] - 1e-9


def test_at_rest_a_deficit_that_explains_more_than_the_error_does_not_lower_the_friction_estimates() -> None:
    # the object rests 0.3 m short of its target and the team delivered none of a 1 kN push: the deficit's
    # filter explains more than the error, so eps points against s and the law alone would lower the friction
    # estimates; a resting object says only that friction holds what it is given
    learnt = np.array([50.0, 5.0, 0.0, 0.0, 0.0, 0.0])
    controller = AdaptiveController(psi_hat=learnt.copy())
    ahead = TrajectorySample(np.array([0.3, 0.0, 0.0]), np.zeros(3), np.zeros(3))
    out = controller.step(np.zeros(3), np.zeros(3), ahead, 0.01, np.array([1000.0, 0.0, 0.0]))
    assert out.composite_error[0] < 0 < out.adaptation_error[0] - controller.gains.dead_zone
    np.testing.assert_array_equal(out.psi_hat[:4], learnt[:4])
    # sliding, such an eps lowers them: the motion says what the friction is
    sliding = AdaptiveController(psi_hat=learnt.copy())
    moving = sliding.step(np.zeros(3), np.array([0.3, 0.0, 0.0]), ahead, 0.01, np.array([1000.0, 0.0, 0.0]))
    assert moving.psi_hat[0] < learnt[0]


def _resting(error: tuple[float, float, float], sliding_n: float = 40.0, reachable=None) -> np.ndarray:
    """The wrench asked for an object at rest with ``error`` (q - q_d) once it has learnt ``sliding_n`` of
    pure Coulomb friction under p. (3,)"""
    controller = AdaptiveController(psi_hat=np.array([sliding_n, 0.0, 0.0, 0.0, 0.0, 0.0]))
    target = TrajectorySample(-np.array(error), np.zeros(3), np.zeros(3))
    return controller.step(np.zeros(3), np.zeros(3), target, 0.01, None, reachable).wrench


@pytest.mark.parametrize("error_m", [0.015, 0.03, 0.3])
def test_at_rest_an_error_beyond_a_centimetre_asks_the_whole_breakaway_force_toward_the_target(
    error_m: float,
) -> None:
    # static friction holds the object until the push exceeds mu m g, whatever the error is: a compensation
    # that shrank with the error would leave it short, its estimate winding up until it broke away and slid on
    wrench = _resting((-error_m, 0.0, 0.0))
    gains = AdaptiveGains()
    feedback = gains.k_d[0] * gains.lambda_per_s * error_m  # K_D lambda sigma(e) <= K_D lambda e
    assert 0.97 * 40.0 < wrench[0] <= 40.0 + feedback + 1e-9
    assert abs(wrench[1]) < 1e-9


def test_within_its_boundary_layer_the_breakaway_fades_so_the_object_stays_put_at_its_target() -> None:
    assert _resting((-0.002, 0.0, 0.0))[0] < 0.5 * 40.0
    assert abs(_resting((0.0, 0.0, 0.0))[0]) < 1e-9


def test_at_rest_the_breakaway_is_asked_in_full_along_the_face_pushed_on_and_only_in_share_across() -> None:
    along_x = np.diag([1.0, 0.0, 1.0])  # a team on -x: it pushes along x and turns the object
    wrench = _resting((-0.03, -0.03, 0.0), reachable=along_x)
    assert wrench[0] > 0.97 * 40.0  # the whole breakaway where a push can break the object away
    # across, the share of the breakaway the error points there (cos 45 deg): no robot gives it, the residual
    # holds it
    assert wrench[1] == pytest.approx(40.0 * math.sqrt(0.5) + 40.0 * 0.03, rel=0.03)
    # unprojected, the breakaway follows the error's direction and leaves the push along x short of it
    assert _resting((-0.03, -0.03, 0.0))[0] < 0.8 * 40.0


def _sliding(error_x_m: float, desired_mps: float, sliding_n: float = 40.0) -> float:
    """The push asked along x for an object sliding along x at 0.1 m/s, ``error_x_m`` past its desired point
    moving at ``desired_mps``, once it has learnt ``sliding_n`` of pure Coulomb friction (N)."""
    controller = AdaptiveController(psi_hat=np.array([sliding_n, 0.0, 0.0, 0.0, 0.0, 0.0]))
    desired = TrajectorySample(np.array([-error_x_m, 0.0, 0.0]), np.array([desired_mps, 0.0, 0.0]),
                               np.zeros(3))
    return float(controller.step(np.zeros(3), np.array([0.1, 0.0, 0.0]), desired, 0.01).wrench[0])


def test_an_object_sliding_onto_its_target_is_braked_by_its_friction_not_pushed_on() -> None:
    # at the target, the path ended: compensating the sliding friction would push it past (36 N of 40 N)
    assert _sliding(0.0, 0.0) < 0.25 * 40.0
    assert _sliding(0.03, 0.0) < 0.25 * 40.0 - AdaptiveGains().k_d[0] * 0.03
    # following a path that still moves, a little ahead or behind, the friction is compensated in full
    gains = AdaptiveGains()
    for error_m in (-0.03, 0.0, 0.03):
        feedback = -gains.k_d[0] * gains.lambda_per_s * error_m
        assert _sliding(error_m, 0.1) == pytest.approx(40.0 + feedback, abs=0.5)


def test_the_reference_velocity_that_closes_a_large_error_is_bounded_along_each_of_the_objects_axes() -> None:
    gains = AdaptiveGains()
    yaw = 0.6
    c, si = math.cos(yaw), math.sin(yaw)
    # 2 m and -3 m off along the object's axes
    q, qd = np.array([2.0 * c + 3.0 * si, 2.0 * si - 3.0 * c, yaw]), np.zeros(3)
    s, qd_r, _ = composite_error(q, qd, TrajectorySample(np.zeros(3), np.zeros(3), np.zeros(3)),
                                 gains.lambda_per_s, gains.error_limit)  # fmt: skip
    in_body = np.array([[c, si], [-si, c]]) @ qd_r[:2]
    bound = gains.lambda_per_s * np.array(gains.error_limit)
    assert np.all(np.abs(in_body) <= bound[0] + 1e-12) and abs(qd_r[2]) <= bound[1] + 1e-12
    assert np.all(np.abs(in_body) > 0.95 * bound[0])  # each axis closes its own error at the bound
    # a small error is the paper's: s = ed + lambda e
    small = np.array([0.004, -0.003, 0.002])
    s, _, _ = composite_error(small, qd, TrajectorySample(np.zeros(3), np.zeros(3), np.zeros(3)),
                              gains.lambda_per_s, gains.error_limit)  # fmt: skip
    np.testing.assert_allclose(s, gains.lambda_per_s * small, rtol=1e-2)


def test_the_saturated_errors_rate_is_its_time_derivative_while_the_object_turns() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        e, ed = rng.normal(size=3) * 0.2, rng.normal(size=3) * 0.1
        yaw, rate = rng.uniform(-3.0, 3.0), rng.normal() * 0.3
        h = 1e-6

        def sigma(t: float, e=e, ed=ed, yaw=yaw, rate=rate) -> np.ndarray:
            return saturated_error(e + ed * t, ed, (0.1, 0.1), yaw + rate * t, rate)[0]

        numeric = (sigma(h) - sigma(-h)) / (2 * h)
        np.testing.assert_allclose(saturated_error(e, ed, (0.1, 0.1), yaw, rate)[1], numeric, atol=1e-7)
