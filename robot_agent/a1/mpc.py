"""The unified loco-manipulation convex MPC (paper eq. 29-32; Di Carlo et al. 2018 with two extra states).

State (15): x = [Theta (roll, pitch, yaw), p (3), omega (3), p_dot (3), g, f_r^w / m (2)], world frame,
with the constant gravity state g = -9.81 and the manipulation reaction on the robot over its mass (eq. 30):

    x_dot = A x + B u,   A[0:3, 6:9] = R_z(yaw)^T,  A[3:6, 9:12] = I,  A[11, 12] = 1,
                         A[9, 13] = A[10, 14] = 1,
                         B[6:9, 3i:3i+3] = I_w^-1 [r_i]_x,  B[9:12, 3i:3i+3] = I / m,

with u = (f_1 .. f_4) the ground reaction forces (12,), r_i the foot positions relative to the COM and I_w the
whole-body inertia in world axes. Zero-order hold: [[A_d, B_d], [0, I]] = expm([[A, B], [0, 0]] dt).

Condensed over N steps (eq. 31-32): X = A_qp x0 + B_qp U, cost ||X - X_ref||_S^2 + alpha ||U||^2, so
H = 2 (B_qp^T S B_qp + alpha I) and g = 2 B_qp^T S (A_qp x0 - X_ref), built from 12 x 12 blocks
(``ConvexMpc.condensed``). Only stance feet's forces are QP
variables (swing feet's forces are exactly zero); each has the friction pyramid |f_x|, |f_y| <= mu f_z and
f_min <= f_z <= f_max. Solved with proxsuite's dense solver, warm-started from the previous solution.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import proxsuite

N_STATES = 15
GRAVITY_MPS2 = 9.81


@dataclass(frozen=True, slots=True)
class MpcParams:
    """Horizon, weights and contact limits of the MPC."""

    horizon: int = 10
    dt_s: float = 0.04
    """prediction step, s (the MPC is re-solved more often than this)"""
    weights: tuple[float, ...] = (20.0, 20.0, 10.0, 20.0, 20.0, 50.0, 0.5, 0.5, 0.5, 2.0, 2.0, 1.0)
    """diagonal of Q on (roll, pitch, yaw, p, omega, p_dot); g and f_r/m are not weighted"""
    alpha: float = 2e-5
    """weight on the forces, 1/N^2"""
    mu: float = 0.3
    """friction coefficient the forces respect (the ground's is not known; a low guess is safe)"""
    f_min_n: float = 2.0
    f_max_n: float = 150.0
    max_iter: int = 200
    eps_abs: float = 1e-4

    def __post_init__(self) -> None:
        if not 1 <= self.horizon <= 50:
            raise ValueError(f"horizon must be in [1, 50], got {self.horizon}")
        if not 0 < self.dt_s <= 0.2:
            raise ValueError(f"dt_s must be in (0, 0.2], got {self.dt_s}")
        if len(self.weights) != 12 or min(self.weights) < 0:
            raise ValueError(f"weights must be 12 numbers >= 0, got {self.weights}")
        if not self.alpha > 0:
            raise ValueError(f"alpha must be > 0, got {self.alpha}")
        if not 0 < self.mu <= 2:
            raise ValueError(f"mu must be in (0, 2], got {self.mu}")
        if not 0 <= self.f_min_n < self.f_max_n:
            raise ValueError(f"f_min_n must be in [0, f_max_n={self.f_max_n}), got {self.f_min_n}")


class MpcSolution(NamedTuple):
    """One MPC solve."""

    forces: np.ndarray
    """(N, 4, 3) ground reaction forces on the feet FR, FL, RR, RL over the horizon, world frame, N"""
    iterations: int
    status: str


def skew(v: np.ndarray) -> np.ndarray:
    """[v]_x such that [v]_x w = v x w. (3, 3)"""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def continuous_model(
    yaw: float, inertia_world: np.ndarray, r_feet: np.ndarray, mass_kg: float
) -> tuple[np.ndarray, np.ndarray]:
    """A (15, 15) and B (15, 12) of eq. 30. r_feet: (4, 3) feet relative to the COM, world frame."""
    c, s = np.cos(yaw), np.sin(yaw)
    a = np.zeros((N_STATES, N_STATES))
    a[0:3, 6:9] = ((c, s, 0.0), (-s, c, 0.0), (0.0, 0.0, 1.0))  # R_z(yaw)^T
    a[3:6, 9:12] = np.eye(3)
    a[11, 12] = 1.0
    a[9, 13] = a[10, 14] = 1.0
    r = np.asarray(r_feet, float)
    skews = np.zeros((4, 3, 3))  # [r_i]_x
    skews[:, 0, 1], skews[:, 0, 2], skews[:, 1, 2] = -r[:, 2], r[:, 1], -r[:, 0]
    skews[:, 1, 0], skews[:, 2, 0], skews[:, 2, 1] = r[:, 2], -r[:, 1], r[:, 0]
    b = np.zeros((N_STATES, 12))
    b[6:9] = (np.linalg.inv(inertia_world) @ skews).transpose(1, 0, 2).reshape(3, 12)
    b[9:12] = np.tile(np.eye(3) / mass_kg, 4)
    return a, b


def expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential: scaling and squaring of a Taylor series of up to 16 terms.

    The series stops as soon as a term vanishes, which makes it exact and cheap for the MPC's block
    [[A, B], [0, 0]]: that matrix is nilpotent (its cube is zero), so expm is I + M + M^2 / 2.
    """
    norm = np.linalg.norm(m, 1)
    squarings = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    scaled = m / 2.0**squarings
    result = np.eye(len(m))
    term = np.eye(len(m))
    for k in range(1, 17):
        term = term @ scaled / k
        if not term.any():
            break
        result += term
    for _ in range(squarings):
        result = result @ result
    return result


def discretise(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order hold: A_d (n, n), B_d (n, m) from expm([[A, B], [0, 0]] dt)."""
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = a, b
    e = expm(block * dt_s)
    return e[:n, :n], e[:n, n:]


def reaction_state(force_on_object_w: np.ndarray, mass_kg: float) -> np.ndarray:
    """f_r^w / m (2,): the reaction the robot feels when it pushes the object with ``force_on_object_w``."""
    return -np.asarray(force_on_object_w[:2], float) / mass_kg


class ConvexMpc:
    """Builds and solves the condensed QP; keeps one warm-started proxsuite QP per number of stance forces."""

    def __init__(self, params: MpcParams = MpcParams()) -> None:
        self.params = params
        n = params.horizon
        self._q = np.zeros(N_STATES)
        self._q[:12] = params.weights
        lag = np.arange(n)[None, :] - np.arange(n)[:, None]  # (N, N): [j, i] -> i - j
        self._upper = lag >= 0
        self._lag_ji = np.where(self._upper, lag, 0)
        self._col_i = np.broadcast_to(np.arange(n)[None, :], (n, n))
        self._qps: dict[int, tuple[proxsuite.proxqp.dense.QP, np.ndarray, np.ndarray, np.ndarray]] = {}
        self._last_forces = np.zeros((n, 4, 3))
        mu = params.mu
        self._friction_rows = np.array(
            [[1.0, 0.0, -mu], [1.0, 0.0, mu], [0.0, 1.0, -mu], [0.0, 1.0, mu], [0.0, 0.0, 1.0]]
        )  # (5, 3)
        self._friction_l = np.array([-np.inf, 0.0, -np.inf, 0.0, params.f_min_n])
        self._friction_u = np.array([0.0, np.inf, 0.0, np.inf, params.f_max_n])

    def condensed(
        self, a_d: np.ndarray, b_d: np.ndarray, x0: np.ndarray, x_ref: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The full Hessian H (N*12, N*12) and gradient g (N*12,) of eq. 32, before removing swing feet.

        With constant A_d, B_d over the horizon, B_qp is block lower-triangular Toeplitz: its block (i, j) is
        A_d^(i-j) B_d. So with P[a, b] = (A_d^a B_d)^T Q (A_d^b B_d) (12, 12),
        H_jl / 2 = sum_{i >= max(j, l)} P[i - j, i - l] + alpha I: sums along the diagonals of P, built by
        the recursion K[a, b] = P[a, b] + K[a - 1, b - 1] on the reversed indices; and g_j / 2 =
        sum_{i >= j} (A_d^(i-j) B_d)^T Q e_i with e_i = x_{i+1} predicted from x0 alone minus its reference.
        Every product is a small batch (no big matrix product, so no multi-threaded BLAS).
        """
        n, q = self.params.horizon, self._q
        powers = np.empty((n + 1, N_STATES, N_STATES))
        powers[0] = np.eye(N_STATES)
        for k in range(n):
            powers[k + 1] = a_d @ powers[k]
        ab = powers[:n] @ b_d  # (N, 15, 12): A_d^k B_d
        ab_cols = ab.transpose(0, 2, 1).reshape(n * 12, N_STATES)  # (N*12, 15): rows (a, input)
        p_ab = (ab_cols * q) @ ab_cols.T  # (N*12, N*12), block (a, b) = P[a, b]
        k_sum = p_ab.reshape(n, 12, n, 12).transpose(0, 2, 1, 3).copy()  # (N, N, 12, 12)
        for a in range(1, n):
            k_sum[a, 1:] += k_sum[a - 1, :-1]
        h = 2.0 * k_sum[::-1, ::-1].transpose(0, 2, 1, 3).reshape(n * 12, n * 12)
        h[np.diag_indices_from(h)] += 2.0 * self.params.alpha
        err = powers[1:] @ x0 - x_ref  # (N, 15)
        w = ab_cols @ (q * err).T  # (N*12, N): (A_d^a B_d)^T Q e_i
        w = w.reshape(n, 12, n)[self._lag_ji, :, self._col_i]  # (N, N, 12): [j, i] -> lag i - j
        g = 2.0 * (w * self._upper[..., None]).sum(axis=1).reshape(n * 12)
        return h, g

    def _qp(self, n_forces: int):
        if n_forces not in self._qps:
            p = self.params
            qp = proxsuite.proxqp.dense.QP(3 * n_forces, 0, 5 * n_forces)
            qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
            qp.settings.max_iter = p.max_iter
            qp.settings.eps_abs = p.eps_abs
            qp.settings.eps_rel = 0.0
            qp.settings.verbose = False
            c = np.kron(np.eye(n_forces), self._friction_rows)  # (5k, 3k)
            lo, hi = np.tile(self._friction_l, n_forces), np.tile(self._friction_u, n_forces)
            self._qps[n_forces] = (qp, c, lo, hi)
        return self._qps[n_forces]

    def solve(
        self,
        x0: np.ndarray,
        x_ref: np.ndarray,
        contact: np.ndarray,
        r_feet: np.ndarray,
        inertia_world: np.ndarray,
        mass_kg: float,
    ) -> MpcSolution:
        """Ground reaction forces over the horizon.

        x0: (15,) measured state; x_ref: (N, 15) reference of x_1 .. x_N; contact: (N, 4) stance flags;
        r_feet: (4, 3) feet relative to the COM, world; inertia_world: (3, 3) about the COM.
        The model is linearised once, at x0's yaw and the current feet, for the whole horizon.
        """
        p = self.params
        n = p.horizon
        a, b = continuous_model(float(x0[2]), inertia_world, r_feet, mass_kg)
        a_d, b_d = discretise(a, b, p.dt_s)
        stance = np.repeat(np.asarray(contact, bool).reshape(n * 4), 3)  # (N*12,)
        k = int(stance.sum()) // 3
        forces = np.zeros((n, 4, 3))
        if k == 0:
            self._last_forces = forces
            return MpcSolution(forces, 0, "no stance feet")
        h_full, g_full = self.condensed(a_d, b_d, np.asarray(x0, float), np.asarray(x_ref, float))
        h = h_full[np.ix_(stance, stance)]  # (3k, 3k)
        g = g_full[stance]  # (3k,)
        qp, c, lo, hi = self._qp(k)
        warm = self._last_forces.reshape(-1)[stance].copy()
        nominal = mass_kg * GRAVITY_MPS2 * n / k  # weight shared by the stance feet of each step
        warm[2::3] = np.where(warm[2::3] > 0, warm[2::3], nominal)
        if qp.results.info.iter == 0 and qp.results.info.status.name == "PROXQP_NOT_RUN":
            qp.init(h, g, None, None, c, lo, hi)
        else:
            qp.update(H=h, g=g)
        qp.solve(warm, None, None)
        forces.reshape(-1)[stance] = qp.results.x
        self._last_forces = forces
        return MpcSolution(forces, int(qp.results.info.iter), qp.results.info.status.name)
