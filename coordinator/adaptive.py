"""Level 1: the object wrench from the adaptive law of Slotine and Li (paper eq. 10-16), or the PD baseline.

With ``e = q - q_d`` (yaw wrapped), the composite error and the reference motion are (eq. 10-11)

    s = ed + lambda e,     qd_r = qd - s = qd_d - lambda e,     qdd_r = qdd_d - lambda ed,

the control law (eq. 14) ``tau = Y_Theta Theta_hat + Y_Psi Psi_hat - K_D s`` and the adaptation laws
(eq. 15-16) ``Theta_hat' = -Gamma_Theta Y_Theta^T s``, ``Psi_hat' = -Gamma_Psi Y_Psi^T s``. Beyond the paper:
the estimates are projected onto physical bounds after every step (clipping is the exact projection for a
diagonal Gamma, so it keeps V' <= 0), and adaptation stops inside a dead zone ``|s| <= dead_zone`` and fades
in continuously outside it, so measurement noise does not make the estimates drift.

The friction regressor is evaluated at the reference velocity qd_r (desired compensation, as in Sadegh and
Horowitz) rather than at qd: V' = -s^T K_D s + s^T (Y_Psi(qd_r) - Y_Psi(qd)) Psi, which is still <= -s^T K_D s
for viscous friction (the extra term is -s^T B s) and keeps a breakaway force at rest for Coulomb friction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from coordinator.object_model import N_PSI, N_THETA, friction_regressor, regressor
from protocol.errors import FieldError
from protocol.trajectory import TrajectorySample


def _positive_vector(name: str, values: tuple[float, ...], n: int) -> None:
    if len(values) != n or not all(math.isfinite(v) and v > 0 for v in values):
        raise FieldError(name, f"expected {n} finite numbers > 0, got {values}")


@dataclass(frozen=True, slots=True)
class AdaptiveGains:
    """Gains of the object controller (SI units: lambda 1/s, K_D N s/m and N m s)."""

    lambda_per_s: float = 1.0
    k_d: tuple[float, float, float] = (40.0, 40.0, 40.0)
    gamma_theta: tuple[float, float, float, float] = (4.0, 0.5, 0.5, 1.0)
    gamma_psi: tuple[float, float, float, float] = (60.0, 10.0, 20.0, 5.0)
    dead_zone: float = 0.01
    """|s| below which the estimates are frozen (m/s-like units of s)"""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lambda_per_s) and self.lambda_per_s > 0):
            raise FieldError("lambda_per_s", f"must be > 0, got {self.lambda_per_s}")
        _positive_vector("k_d", self.k_d, 3)
        _positive_vector("gamma_theta", self.gamma_theta, N_THETA)
        _positive_vector("gamma_psi", self.gamma_psi, N_PSI)
        if not (math.isfinite(self.dead_zone) and self.dead_zone >= 0):
            raise FieldError("dead_zone", f"must be >= 0, got {self.dead_zone}")


@dataclass(frozen=True, slots=True)
class ParameterBounds:
    """Physical bounds the estimates are projected onto: m > 0, I_p > 0, friction parameters >= 0."""

    theta_lo: tuple[float, float, float, float] = (0.5, -60.0, -60.0, 0.02)
    theta_hi: tuple[float, float, float, float] = (300.0, 60.0, 60.0, 400.0)
    psi_hi: tuple[float, float, float, float] = (3000.0, 500.0, 300.0, 300.0)

    def __post_init__(self) -> None:
        if not (self.theta_lo[0] > 0 and self.theta_lo[3] > 0):
            raise FieldError("theta_lo", f"mass and inertia bounds must be > 0, got {self.theta_lo}")
        if not all(lo < hi for lo, hi in zip(self.theta_lo, self.theta_hi, strict=True)):
            raise FieldError("theta_hi", "every upper bound must exceed its lower bound")
        if not all(v > 0 for v in self.psi_hi):
            raise FieldError("psi_hi", f"must all be > 0, got {self.psi_hi}")

    def project(self, theta: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.clip(theta, self.theta_lo, self.theta_hi), np.clip(psi, 0.0, self.psi_hi)


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """One tick of level 1."""

    wrench: np.ndarray
    """(3,) tau = [F_x, F_y, M_p]: world-frame force (N) and moment about p (N m)"""
    composite_error: np.ndarray
    """(3,) s"""
    theta_hat: np.ndarray
    """(4,) [m, m r_x, m r_y, I_p] estimate (after this tick's adaptation)"""
    psi_hat: np.ndarray
    """(4,) friction estimate"""


def tracking_error(q: np.ndarray, qd: np.ndarray, desired: TrajectorySample) -> tuple[np.ndarray, np.ndarray]:
    """e = q - q_d with the yaw difference wrapped to [-pi, pi), and ed = qd - qd_d. (3,), (3,)"""
    e = q - desired.q
    e[2] = math.remainder(e[2], 2 * math.pi)
    return e, qd - desired.qd


def composite_error(
    q: np.ndarray, qd: np.ndarray, desired: TrajectorySample, lambda_per_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s (eq. 10), qd_r (eq. 11) and qdd_r for measured ``q``, ``qd`` (3,). Each (3,)."""
    e, ed = tracking_error(q, qd, desired)
    s = ed + lambda_per_s * e
    return s, qd - s, desired.qdd - lambda_per_s * ed


@dataclass(slots=True)
class AdaptiveController:
    """The adaptive object controller; ``theta_hat``/``psi_hat`` are its state."""

    gains: AdaptiveGains = field(default_factory=AdaptiveGains)
    bounds: ParameterBounds = field(default_factory=ParameterBounds)
    theta_hat: np.ndarray = field(default_factory=lambda: np.array([2.0, 0.0, 0.0, 0.3]))
    psi_hat: np.ndarray = field(default_factory=lambda: np.zeros(N_PSI))

    def __post_init__(self) -> None:
        self.theta_hat, self.psi_hat = self.bounds.project(
            np.asarray(self.theta_hat, float), np.asarray(self.psi_hat, float)
        )

    def step(
        self, q: np.ndarray, qd: np.ndarray, desired: TrajectorySample, dt_s: float, adapt: bool = True
    ) -> ControlOutput:
        """The wrench for this tick (eq. 14), then one explicit Euler step of the adaptation (eq. 15-16).

        ``adapt=False`` freezes the estimates: the caller knows the wrench asked last was not delivered (the
        team could not produce it), and the adaptation law is only valid when the asked wrench acts.
        """
        g = self.gains
        s, qd_r, qdd_r = composite_error(q, qd, desired, g.lambda_per_s)
        y_theta = regressor(q, qd, qd_r, qdd_r)  # (3, 4)
        # friction is compensated along the reference velocity, which points at the target even at rest
        # (along qd it vanishes exactly when static friction must be broken); see the module docstring
        y_psi = friction_regressor(qd_r)  # (3, 4)
        wrench = y_theta @ self.theta_hat + y_psi @ self.psi_hat - np.asarray(g.k_d) * s
        norm = float(np.linalg.norm(s))
        if adapt and norm > g.dead_zone:
            scale = dt_s * (1.0 - g.dead_zone / norm)  # continuous at the dead zone's edge
            theta = self.theta_hat - scale * np.asarray(g.gamma_theta) * (y_theta.T @ s)
            psi = self.psi_hat - scale * np.asarray(g.gamma_psi) * (y_psi.T @ s)
            self.theta_hat, self.psi_hat = self.bounds.project(theta, psi)
        return ControlOutput(wrench, s, self.theta_hat.copy(), self.psi_hat.copy())


@dataclass(slots=True)
class PDController:
    """The paper's baseline: level 1 is ``tau = -K_D s`` only, no model and no adaptation."""

    gains: AdaptiveGains = field(default_factory=AdaptiveGains)

    def step(
        self, q: np.ndarray, qd: np.ndarray, desired: TrajectorySample, dt_s: float, adapt: bool = True
    ) -> ControlOutput:
        s, _, _ = composite_error(q, qd, desired, self.gains.lambda_per_s)
        return ControlOutput(-np.asarray(self.gains.k_d) * s, s, np.zeros(N_THETA), np.zeros(N_PSI))
