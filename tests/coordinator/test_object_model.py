"""The planar object model about p (eq. 3-6, 12-13), checked against itself and against MuJoCo."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from coordinator.adaptive import AdaptiveController, AdaptiveGains
from coordinator.object_model import (
    coriolis_matrix,
    friction_regressor,
    inertia_matrix,
    regressor,
    sliding_parameters,
    true_parameters,
)

RNG = np.random.default_rng(7)


def _random_theta() -> np.ndarray:
    mass = RNG.uniform(1.0, 20.0)
    return true_parameters(mass, tuple(RNG.uniform(-0.5, 0.5, 2)), RNG.uniform(0.1, 3.0))


@pytest.mark.parametrize("trial", range(20))
def test_regressor_times_parameters_equals_the_model(trial: int) -> None:
    theta = _random_theta()
    q, qd, qd_r, qdd_r = (RNG.uniform(-3, 3, 3) for _ in range(4))
    expected = inertia_matrix(theta, q) @ qdd_r + coriolis_matrix(theta, q, qd) @ qd_r
    np.testing.assert_allclose(regressor(q, qd, qd_r, qdd_r) @ theta, expected, atol=1e-12)


@pytest.mark.parametrize("trial", range(10))
def test_hdot_minus_two_c_is_skew_symmetric(trial: int) -> None:
    theta = _random_theta()
    q, qd = RNG.uniform(-3, 3, 3), RNG.uniform(-2, 2, 3)
    h = 1e-6
    h_dot = (inertia_matrix(theta, q + h * qd) - inertia_matrix(theta, q - h * qd)) / (2 * h)
    n = h_dot - 2 * coriolis_matrix(theta, q, qd)
    np.testing.assert_allclose(n + n.T, 0.0, atol=1e-6)


def test_inertia_matrix_is_positive_definite() -> None:
    for _ in range(20):
        assert np.all(np.linalg.eigvalsh(inertia_matrix(_random_theta(), RNG.uniform(-3, 3, 3))) > 0)


def _planar_body(mass: float, com: tuple[float, float], inertia_zz: float) -> mujoco.MjModel:
    """A body on slide x, slide y, hinge z at its frame origin p, with its COM at ``com`` (body frame)."""
    spec = mujoco.MjSpec()
    spec.option.gravity = [0, 0, 0]
    body = spec.worldbody.add_body(name="object")
    slide, hinge = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE
    for name, kind, axis in (("x", slide, [1, 0, 0]), ("y", slide, [0, 1, 0]), ("yaw", hinge, [0, 0, 1])):
        body.add_joint(name=name, type=kind, axis=axis)
    body.explicitinertial = True
    body.mass = mass
    body.ipos = [com[0], com[1], 0.0]
    body.inertia = [1.0, 1.0, inertia_zz]
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0], mass=0, contype=0, conaffinity=0)
    return spec.compile()


@pytest.mark.parametrize("trial", range(5))
def test_model_matches_mujoco_for_a_known_wrench_at_p(trial: int) -> None:
    mass, com, i_zz = RNG.uniform(2, 15), tuple(RNG.uniform(-0.4, 0.4, 2)), RNG.uniform(0.2, 2.0)
    model = _planar_body(mass, com, i_zz)
    data = mujoco.MjData(model)
    data.qpos[:] = RNG.uniform(-1, 1, 3)
    data.qvel[:] = RNG.uniform(-1, 1, 3)
    wrench = RNG.uniform(-20, 20, 3)  # F_x, F_y at p, M_p: the joints' generalised forces
    data.qfrc_applied[:] = wrench
    mujoco.mj_forward(model, data)
    # r_p goes from the COM to p
    theta = true_parameters(mass, (-com[0], -com[1]), i_zz)
    q, qd, qdd = data.qpos.copy(), data.qvel.copy(), data.qacc.copy()
    modelled = inertia_matrix(theta, q) @ qdd + coriolis_matrix(theta, q, qd) @ qd
    np.testing.assert_allclose(modelled, wrench, atol=1e-8)


@pytest.mark.parametrize("trial", range(10))
def test_the_sliding_wrench_is_the_same_whatever_centre_of_pressure_is_assumed(trial: int) -> None:
    theta, prior = _random_theta(), tuple(RNG.uniform(-0.6, 0.6, 2))
    q, qd = RNG.uniform(-3, 3, 3), RNG.uniform(-1, 1, 3)
    sliding_n = RNG.uniform(5.0, 100.0)
    plain = friction_regressor(q, qd) @ sliding_parameters(sliding_n, theta)
    assumed = friction_regressor(q, qd, prior) @ sliding_parameters(sliding_n, theta, prior)
    np.testing.assert_allclose(assumed, plain, atol=1e-9)


def test_a_controller_assuming_the_centroid_needs_no_moment_parameter_for_a_centred_object() -> None:
    # p at a corner of a 0.8 x 1.2 m box whose COM lies under its centroid: once mu m g is known, the
    # friction's moment about p is compensated with the two moment parameters still at zero
    footprint = (0.0, 0.8, 0.0, 1.2)
    controller = AdaptiveController.with_centroid_prior(AdaptiveGains(), footprint)
    theta = true_parameters(10.0, (-0.4, -0.6), 1.5)
    q, qd = np.array([0.3, -0.2, 0.5]), np.array([0.2, 0.1, 0.0])
    truth = friction_regressor(q, qd) @ sliding_parameters(49.0, theta)
    assumed = friction_regressor(q, qd, controller.r_prior) @ np.array([49.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(assumed, truth, atol=1e-9)
    assert abs(truth[2]) > 10.0  # the moment is large: without the prior it would be left to learn
    np.testing.assert_allclose(controller.theta_hat[1:3] / controller.theta_hat[0], (-0.4, -0.6))
