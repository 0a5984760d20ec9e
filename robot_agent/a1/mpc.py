"""The unified loco-manipulation convex MPC (paper eq. 29-32; Di Carlo et al. 2018 with two extra states).

State (15): x = [Theta (roll, pitch, yaw), p (3), omega (3), p_dot (3), g, f_r^w / m (2)], world frame,
with the constant gravity state g = -9.81 and the manipulation reaction on the robot over its mass (eq. 30):

    x_dot = A x + B u,   A[0:3, 6:9] = R_z(yaw)^T,  A[3:6, 9:12] = I,  A[11, 12] = 1,
                         A[9, 13] = A[10, 14] = 1,
                         B[6:9, 3i:3i+3] = I_w^-1 [r_i]_x,  B[9:12, 3i:3i+3] = I / m,

with u = (f_1 .. f_4) the ground reaction forces (12,), r_i the foot positions relative to the COM and I_w the
whole-body inertia in world axes. Zero-order hold: [[A_d, B_d], [0, I]] = expm([[A, B], [0, 0]] dt).

Condensed over N steps (eq. 31-32): X = A_qp x0 + B_qp U, cost ||X - X_ref||_S^2 + alpha ||U||^2, so
H = 2 (B_qp^T S B_qp + alpha I) and g = 2 B_qp^T S (A_qp x0 - X_ref), in closed form from three 15 x 12
matrices because A_d - I is nilpotent (``ConvexMpc``), and only over the stance feet's forces: the swing
feet's are not QP variables, so they are exactly zero. The QP's forces are in the trunk's yaw frame
(h = forward, lateral, up; f_world = R_z(yaw) f_h, so B_d's force columns are turned by R_z(yaw)), where each
stance force has the friction rectangle

    |f_fwd| <= s mu f_z,   |f_lat| <= sqrt(1 - s^2) mu f_z,   f_min <= f_z <= f_max,

inscribed in the cone ||f_xy|| <= mu f_z (s = ``forward_share``): a world-axis pyramid |f_x|, |f_y| <= mu
f_z lets ||f_xy|| reach sqrt(2) mu f_z, and a trotting A1 pushing against a fixed box uses up to 1.41 mu
(measured), so its feet would slip on ground of friction mu. Pushing is along the heading, so most of the
cone goes forward.
Solved with proxsuite's dense solver: one QP per number of stance forces (its constraints depend on nothing
else), given only the new H and g each solve (and C when ``set_friction`` changed mu) and warm-started from
the previous solution.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from protocol.errors import FieldError
from protocol.qp import proxqp  # the scalar build: answers independent of the heap layout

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
    mu: float = 0.35
    """friction coefficient the forces respect at the start (``ConvexMpc.set_friction`` changes it)"""
    forward_share: float = 0.9
    """share s of the cone's radius mu f_z allowed along the heading; sqrt(1 - s^2) of it goes sideways"""
    f_min_n: float = 2.0
    f_max_n: float = 150.0
    max_iter: int = 200
    eps_abs: float = 1e-4

    def __post_init__(self) -> None:
        if not 1 <= self.horizon <= 50:
            raise FieldError("horizon", f"must be in [1, 50], got {self.horizon}")
        if not 0 < self.dt_s <= 0.2:
            raise FieldError("dt_s", f"must be in (0, 0.2], got {self.dt_s}")
        if len(self.weights) != 12 or min(self.weights) < 0:
            raise FieldError("weights", f"must be 12 numbers >= 0, got {self.weights}")
        if not self.alpha > 0:
            raise FieldError("alpha", f"must be > 0, got {self.alpha}")
        if not 0 < self.mu <= 2:
            raise FieldError("mu", f"must be in (0, 2], got {self.mu}")
        if not 0 < self.forward_share < 1:
            raise FieldError("forward_share", f"must be in (0, 1), got {self.forward_share}")
        if not 0 <= self.f_min_n < self.f_max_n:
            raise FieldError("f_min_n", f"must be in [0, f_max_n={self.f_max_n}), got {self.f_min_n}")


def _constant_dynamics() -> np.ndarray:
    """The entries of A (15, 15) that do not depend on the state: p_dot, g and f_r/m drive p and p_dot."""
    a = np.zeros((N_STATES, N_STATES))
    a[3:6, 9:12] = np.eye(3)
    a[11, 12] = 1.0
    a[9, 13] = a[10, 14] = 1.0
    return a


_A_CONSTANT = _constant_dynamics()
_CROSS = np.array([[[0, 0, 0], [0, 0, -1], [0, 1, 0]], [[0, 0, 1], [0, 0, 0], [-1, 0, 0]],
                   [[0, -1, 0], [1, 0, 0], [0, 0, 0]]], float)  # fmt: skip
"""(3, 3, 3): [r]_x = sum_k r_k _CROSS[k]"""
_SKEW_ROWS = np.einsum("kab,ij->ikajb", _CROSS, np.eye(4)).reshape(12, 36)
"""(12, 36): r_feet (12,) @ _SKEW_ROWS = [[r_1]_x .. [r_4]_x] (3, 12), flattened"""
_FORCE_TO_ACCEL = np.tile(np.eye(3), 4)  # (3, 12)


def continuous_model(
    yaw: float, inertia_world: np.ndarray, r_feet: np.ndarray, mass_kg: float
) -> tuple[np.ndarray, np.ndarray]:
    """A (15, 15) and B (15, 12) of eq. 30. r_feet: (4, 3) feet relative to the COM, world frame."""
    c, s = math.cos(yaw), math.sin(yaw)
    a = _A_CONSTANT.copy()
    a[0, 6], a[0, 7], a[1, 6], a[1, 7], a[2, 8] = c, s, -s, c, 1.0  # R_z(yaw)^T
    b = np.zeros((N_STATES, 12))
    skews = (np.asarray(r_feet, float).reshape(12) @ _SKEW_ROWS).reshape(3, 12)
    b[6:9] = np.linalg.inv(inertia_world) @ skews
    b[9:12] = _FORCE_TO_ACCEL / mass_kg
    return a, b


def discretise(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order hold: A_d (n, n), B_d (n, m) of expm([[A, B], [0, 0]] dt), for the MPC's A with A^3 = 0.

    The block M = [[A, B], [0, 0]] dt has M^k = [[A^k, A^(k-1) B], [0, 0]] dt^k, and A^2 B = 0 too (B drives
    only the rates, which A^2 maps to nothing), so the exponential's series ends after three terms:
        A_d = I + A dt + A^2 dt^2 / 2,   B_d = B dt + A B dt^2 / 2.
    """
    a2 = a @ a
    if (a2 @ a).any() or (a2 @ b).any():
        raise ValueError("the model's A must have A^3 = 0 and A^2 B = 0 (see ConvexMpc)")
    a_d = a * dt_s + a2 * (0.5 * dt_s * dt_s)
    a_d.flat[:: len(a) + 1] += 1.0
    return a_d, b * dt_s + (a @ b) * (0.5 * dt_s * dt_s)


def reaction_state(force_on_object_w: Sequence[float], mass_kg: float) -> tuple[float, float]:
    """f_r^w / m (x, y): the reaction the robot feels when it pushes the object with ``force_on_object_w``."""
    return -float(force_on_object_w[0]) / mass_kg, -float(force_on_object_w[1]) / mass_kg


def binomials(n: int) -> np.ndarray:
    """C(k, m) for m = 0, 1, 2 and k = 0 .. n: (3, n + 1)."""
    k = np.arange(n + 1.0)
    return np.stack([np.ones(n + 1), k, k * (k - 1.0) / 2.0])


@dataclass(frozen=True, slots=True)
class ForceSelection:
    """The QP's variables for one contact table: the stance feet's forces, in (step, foot, axis) order."""

    columns: np.ndarray
    """(3k,) indices of the kept forces among the N*12 of the horizon"""
    hessian_index: np.ndarray
    """(3k, 3k) flat indices of H's kept entries in its (N, N, 12, 12) block layout [j, l, r, s]"""

    @staticmethod
    def of(contact: np.ndarray) -> ForceSelection:
        """contact: (N, 4) stance flags."""
        n = len(contact)
        columns = np.flatnonzero(np.repeat(np.asarray(contact, bool).reshape(-1), 3))
        step, axis = np.divmod(columns, 12)
        index = (step[:, None] * n + step[None, :]) * 144 + axis[:, None] * 12 + axis[None, :]
        return ForceSelection(columns, index)


@dataclass(frozen=True, slots=True)
class MpcTiming:
    """Where one solve's time went, s."""

    model_s: float
    """the continuous model and its discretisation"""
    condense_s: float
    """the condensed QP's H and g for the stance feet"""
    qp_s: float
    """proxsuite's update and solve, with the warm start"""

    @property
    def total_s(self) -> float:
        return self.model_s + self.condense_s + self.qp_s


class MpcSolution(NamedTuple):
    """One MPC solve."""

    forces: np.ndarray
    """(N, 4, 3) ground reaction forces on the feet FR, FL, RR, RL over the horizon, world frame, N"""
    iterations: int
    status: str
    timing: MpcTiming


class _Qp(NamedTuple):
    solver: proxqp.dense.QP
    c: np.ndarray
    """(5k, 3k) friction rectangle and normal force rows, block-diagonal"""
    lower: np.ndarray
    upper: np.ndarray
    mu: float
    """the friction coefficient its C was built with"""


class ConvexMpc:
    """Builds and solves the condensed QP; keeps one warm-started proxsuite QP per number of stance forces.

    A_d = I + D with D = A dt + A^2 dt^2 / 2 nilpotent, D^3 = 0: in A, angles and positions are driven only
    by the rates, the linear rates only by g and f_r/m, and nothing drives omega, g or f_r/m (A^3 = 0). So
    A_d^k = sum_{m <= 2} C(k, m) D^m, and every block of the condensed QP is a combination, with binomial
    coefficients that depend only on the horizon, of the three matrices M_m = D^m B_d (15, 12):
        H_jl / 2 = sum_{m, o} S[j, l, m, o] M_m^T Q M_o + alpha I [j == l],
        S[j, l, m, o] = sum_{i >= max(j, l)} C(i - j, m) C(i - l, o),
        g_j / 2 = sum_m M_m^T Q sum_{i >= j} C(i - j, m) e_i,   e_i = sum_m C(i + 1, m) D^m x0 - x_ref_i.
    S is built once; a solve costs a (36, 15) Gram product and one (N^2, 9) x (9, 144) product, with no matrix
    power and no multi-threaded BLAS call. This is exact, not an approximation of eq. 32.
    """

    _MAX_SELECTIONS = 256
    """contact tables kept (a periodic gait has a few dozen); beyond that the cache starts over"""

    def __init__(self, params: MpcParams = MpcParams()) -> None:
        self.params = params
        n = params.horizon
        self._q2 = np.zeros(N_STATES)  # 2 Q: eq. 32's factor 2 applied once
        self._q2[:12] = 2.0 * np.asarray(params.weights)
        self._eye = np.eye(N_STATES)
        binom = binomials(n)
        lag = np.arange(n)[None, :] - np.arange(n)[:, None]  # [j, i] = i - j
        c_lag = np.where(lag >= 0, binom[:, np.maximum(lag, 0)], 0.0)  # (3, N, N): [m, j, i] = C(i - j, m)
        self._s = np.einsum("mji,oli->jlmo", c_lag, c_lag).reshape(n * n, 9)  # (N^2, 9)
        self._c_lag = c_lag.reshape(3 * n, n)  # (3N, N)
        self._c_step = binom[:, 1:].T.copy()  # (N, 3): [i, m] = C(i + 1, m)
        self._selections: dict[bytes, ForceSelection] = {}
        self._qps: dict[int, _Qp] = {}
        self._last_forces = np.zeros(n * 12)  # yaw frame
        self.mu = params.mu
        self._friction_l = np.array([-np.inf, 0.0, -np.inf, 0.0, params.f_min_n])
        self._friction_u = np.array([0.0, np.inf, 0.0, np.inf, params.f_max_n])

    def set_friction(self, mu: float) -> None:
        """The friction coefficient the next solves respect (each QP's C is rebuilt once, when it changes)."""
        if not 0 < mu <= 2:
            raise FieldError("mu", f"must be in (0, 2], got {mu}")
        self.mu = float(mu)

    def _friction_rows(self, mu: float) -> np.ndarray:
        """(5, 3) rows on (f_fwd, f_lat, f_z): the rectangle inscribed in the cone, then f_z's bounds."""
        fwd = self.params.forward_share * mu
        lat = math.sqrt(1.0 - self.params.forward_share**2) * mu
        return np.array(
            [[1.0, 0.0, -fwd], [1.0, 0.0, fwd], [0.0, 1.0, -lat], [0.0, 1.0, lat], [0.0, 0.0, 1.0]]
        )

    def condensed(
        self, a_d: np.ndarray, b_d: np.ndarray, x0: np.ndarray, x_ref: np.ndarray, selection: ForceSelection
    ) -> tuple[np.ndarray, np.ndarray]:
        """H (3k, 3k) and g (3k,) of eq. 32 over the ``selection``'s forces (see the class docstring).

        a_d (15, 15), b_d (15, 12): the discretised model; x0 (15,); x_ref (N, 15): references of x_1 .. x_N.
        """
        n = self.params.horizon
        d = a_d - self._eye
        d2 = d @ d
        if (d2 @ d).any():
            raise ValueError("A_d - I must be nilpotent of index 3 (see ConvexMpc); the model's A is not")
        m = np.stack((b_d, d @ b_d, d2 @ b_d))  # (3, 15, 12): M_m = D^m B_d
        m_rows = m.transpose(0, 2, 1).reshape(36, N_STATES)  # [(m, r), x]
        gram = ((m_rows * self._q2) @ m_rows.T).reshape(3, 12, 3, 12)  # 2 M_m^T Q M_o: [m, r, o, s]
        blocks = self._s @ gram.transpose(0, 2, 1, 3).reshape(9, 144)  # (N^2, 144): H's [j, l, r, s]
        h = blocks.take(selection.hessian_index)  # (3k, 3k)
        h.flat[:: len(h) + 1] += 2.0 * self.params.alpha
        err = self._c_step @ np.stack((x0, d @ x0, d2 @ x0)) - x_ref  # (N, 15): e_i
        lagged = (self._c_lag @ (err * self._q2)).reshape(3, n, N_STATES)  # 2 Q sum_i C(i - j, m) e_i
        g = np.matmul(lagged, m).sum(axis=0)  # (N, 12)
        return h, g.take(selection.columns)

    def _selection(self, contact: np.ndarray) -> ForceSelection:
        key = np.asarray(contact, bool).tobytes()
        selection = self._selections.get(key)
        if selection is None:
            if len(self._selections) >= self._MAX_SELECTIONS:
                self._selections.clear()
            selection = self._selections[key] = ForceSelection.of(contact)
        return selection

    def _qp(self, n_forces: int) -> _Qp:
        if n_forces not in self._qps:
            p = self.params
            solver = proxqp.dense.QP(3 * n_forces, 0, 5 * n_forces)
            solver.settings.initial_guess = proxqp.InitialGuess.WARM_START
            solver.settings.max_iter = p.max_iter
            solver.settings.eps_abs = p.eps_abs
            solver.settings.eps_rel = 0.0
            solver.settings.verbose = False
            c = np.kron(np.eye(n_forces), self._friction_rows(self.mu))
            lower, upper = np.tile(self._friction_l, n_forces), np.tile(self._friction_u, n_forces)
            self._qps[n_forces] = _Qp(solver, c, lower, upper, self.mu)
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
        The model is linearised once, at x0's yaw and the current feet, for the whole horizon; the QP's forces
        are in that yaw's frame and are turned back to world axes.
        """
        start = time.perf_counter()
        p = self.params
        n = p.horizon
        x0 = np.asarray(x0, float)
        a, b = continuous_model(float(x0[2]), inertia_world, r_feet, mass_kg)
        a_d, b_d = discretise(a, b, p.dt_s)
        cos_yaw, sin_yaw = math.cos(float(x0[2])), math.sin(float(x0[2]))
        turn = np.array([[cos_yaw, -sin_yaw], [sin_yaw, cos_yaw]])  # R_z(yaw) on (x, y)
        b_d = b_d.reshape(N_STATES, 4, 3).copy()
        b_d[..., :2] = b_d[..., :2] @ turn  # B_d R: the columns take yaw-frame forces
        b_d = b_d.reshape(N_STATES, 12)
        modelled = time.perf_counter()
        selection = self._selection(contact)
        forces = np.zeros(n * 12)
        k = len(selection.columns) // 3
        if k == 0:
            self._last_forces = forces
            timing = MpcTiming(modelled - start, 0.0, 0.0)
            return MpcSolution(forces.reshape(n, 4, 3), 0, "no stance feet", timing)
        h, g = self.condensed(a_d, b_d, x0, np.asarray(x_ref, float), selection)
        condensed = time.perf_counter()
        qp = self._qp(k)
        warm = self._last_forces.take(selection.columns)
        # a foot that just touched down starts from its share of the weight, not from zero
        nominal = mass_kg * GRAVITY_MPS2 * n / k
        warm[2::3] = np.where(warm[2::3] > 0, warm[2::3], nominal)
        if qp.solver.results.info.status == proxqp.QPSolverOutput.PROXQP_NOT_RUN:
            qp.solver.init(h, g, None, None, qp.c, qp.lower, qp.upper)
        elif qp.mu != self.mu:  # the belief in the ground's friction moved: new rows, same structure
            qp = self._qps[k] = qp._replace(c=np.kron(np.eye(k), self._friction_rows(self.mu)), mu=self.mu)
            qp.solver.update(H=h, g=g, C=qp.c)
        else:
            qp.solver.update(H=h, g=g)
        qp.solver.solve(warm, None, None)
        forces[selection.columns] = qp.solver.results.x
        self._last_forces = forces.copy()
        world = forces.reshape(n, 4, 3)
        world[..., :2] = world[..., :2] @ turn.T  # f_world = R f_h
        info = qp.solver.results.info
        timing = MpcTiming(modelled - start, condensed - modelled, time.perf_counter() - condensed)
        return MpcSolution(world, int(info.iter), info.status.name, timing)
