"""Level 2: sharing the object wrench out as push forces F_r,i >= 0 and contact offsets d_i (paper eq. 20).

In the object frame about p, robot i pushes with ``f_i = F_i n_i`` at ``r_i = r_i0 + d_i t_i``
(t_i = (-n_y, n_x), so ``t_i x n_i = -1``). The moment ``sum r_i x f_i = sum (r_i0 x n_i) F_i - sum d_i F_i``
is bilinear in (F, d). It is made exact and convex by lifting ``w_i = d_i F_i``:

- the wrench equalities become linear in (F, w), and are softened by a slack sigma with a heavy weight, so
  an unreachable wrench yields the closest reachable one and the residual is reported;
- ``d_lo <= d_i <= d_hi`` with ``F_i >= 0`` is exactly ``d_lo F_i <= w_i <= d_hi F_i``;
- the smoothness term ``gamma3 (d_i - d_prev_i)^2`` becomes ``gamma3 (w_i - d_prev_i F_i)^2 =
  gamma3 F_i^2 (d_i - d_prev_i)^2``: the same penalty weighted by the force, a quadratic in (F, w);
- afterwards ``d_i = w_i / F_i`` where F_i > 0; a robot with no force keeps its previous offset.

So the QP in x = [F (n), w (n), sigma (3)] is

    min  gamma1 |F|^2 + gamma2 |F - F_prev|^2 + gamma3 sum (w_i - d_prev_i F_i)^2 + rho |sigma|^2
    s.t. sum F_i n_i + sigma_xy = F_body,  sum (r_i0 x n_i) F_i - sum w_i + sigma_M = M_p,
         F_lo,i <= F_i <= F_hi,i,  d_lo,i F_i <= w_i <= d_hi,i F_i,

solved by proxsuite and warm-started from the previous solution. The force window [F_lo, F_hi] is the
caller's: each robot's own limit intersected with a rate limit around its last force, so an allocation cannot
jump (``0 <= F_lo``). The tolerances are ones the problem can meet: the slack's weight (1e5) is eight orders
above the force weights, enough for a wrench error well under a millinewton (at 1e7 the QP is conditioned so
badly that solves end at the iteration limit); the objective is scaled by the asked wrench's size, so a wrench
far out of reach converges as fast as a small one. A solve that does not converge is tried once more from a
cold start, then once more with the objective scaled from ``RETRY_SCALE_N`` up (a wrench of tens of newtons
that no robot can give, while the robots' offset windows are millimetres wide, also ends at the iteration
limit unscaled), then reported and its last answer held. The heuristic baseline (eq. 28) uses the same QP
with d fixed: substituting w = d F leaves a QP in x = [F (n), sigma (3)] with moment arms ``r_i0 x n_i - d_i``
(pinning w between equal bounds instead makes the solver crawl: tens of thousands of iterations).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from protocol.errors import FieldError, check_finite
from protocol.qp import proxqp  # the scalar build: answers independent of the heap layout

MIN_FORCE_FOR_OFFSET_N = 1e-3
SOLVED = "PROXQP_SOLVED"
OBJECTIVE_SCALE_N = 100.0
"""above this wrench (its largest entry, N or N m) the QP's objective is scaled down by its square"""
RETRY_SCALE_N = 1.0
"""the scale of the last try of a solve that did not converge"""


@dataclass(frozen=True, slots=True)
class ContactSite:
    """Where one robot can push: nominal point r_i0, inward normal n_i, tangent t_i (object frame about p)."""

    robot_id: str
    face: str
    nominal_point: np.ndarray
    """(2,) r_i0, m"""
    normal: np.ndarray
    """(2,) unit n_i, pointing into the object"""
    tangent: np.ndarray
    """(2,) unit t_i = (-n_y, n_x)"""
    offset_lo_m: float
    offset_hi_m: float
    force_limit_n: float
    """F_hi: the most this robot may be asked this tick, N"""
    in_contact: bool
    """whether the robot takes part in the QP (pushing, or being ramped out)"""
    force_min_n: float = 0.0
    """F_lo: the least it must be asked this tick (a rate limit around its last force), N; <= force_limit_n"""
    row: tuple[float, ...] = field(init=False, repr=False, compare=False)
    """what the QP reads of it, in one row: n_x, n_y, r_i0 x n_i, F_hi, F_lo, d_lo, d_hi"""

    def __post_init__(self) -> None:
        for name in ("nominal_point", "normal", "tangent"):
            value = np.asarray(getattr(self, name), float)
            if value.shape != (2,) or not np.all(np.isfinite(value)):
                raise FieldError(
                    f"contact_site[{self.robot_id}].{name}", f"expected 2 finite numbers, got {value}"
                )
            object.__setattr__(self, name, value)
        if abs(np.linalg.norm(self.normal) - 1.0) > 1e-6:
            raise FieldError(f"contact_site[{self.robot_id}].normal", "must be a unit vector")
        if not self.offset_lo_m <= self.offset_hi_m:
            raise FieldError(f"contact_site[{self.robot_id}].offset_lo_m", "must be <= offset_hi_m")
        if not (math.isfinite(self.force_limit_n) and self.force_limit_n >= 0):
            raise FieldError(
                f"contact_site[{self.robot_id}].force_limit_n", f"must be >= 0, got {self.force_limit_n}"
            )
        if not (math.isfinite(self.force_min_n) and 0 <= self.force_min_n <= self.force_limit_n):
            raise FieldError(
                f"contact_site[{self.robot_id}].force_min_n",
                f"must be in [0, force_limit_n = {self.force_limit_n}], got {self.force_min_n}",
            )
        (p0, p1), (n0, n1) = self.nominal_point.tolist(), self.normal.tolist()
        limits = (self.force_limit_n, self.force_min_n, self.offset_lo_m, self.offset_hi_m)
        object.__setattr__(self, "row", (n0, n1, p0 * n1 - p1 * n0, *map(float, limits)))

    def point(self, offset_m: float) -> np.ndarray:
        """r_i = r_i0 + d_i t_i. (2,)"""
        return self.nominal_point + offset_m * self.tangent


@dataclass(frozen=True, slots=True)
class AllocationWeights:
    """The cost weights of eq. 20 and the slack weight rho (units: 1/N^2, 1/N^2, 1/(N m)^2, 1/N^2)."""

    gamma1: float = 1e-3
    gamma2: float = 1e-2
    gamma3: float = 1e-2
    slack: float = 1e5

    def __post_init__(self) -> None:
        check_finite(self, ("gamma1", "gamma2", "gamma3", "slack"))
        if self.slack <= 0:
            raise FieldError("slack", f"must be > 0, got {self.slack}")


@dataclass(frozen=True, slots=True)
class AllocationResult:
    """The QP's answer for every site given, in the order given."""

    force_n: np.ndarray
    """(n,) F_r,i; exactly 0 for sites out of contact"""
    offset_m: np.ndarray
    """(n,) d_i"""
    achieved_wrench: np.ndarray
    """(3,) [F_x, F_y, M_p] in the object frame that the forces produce"""
    residual: np.ndarray
    """(3,) asked minus achieved"""
    status: str
    solve_time_s: float
    solved: bool = True
    """False when the solver did not converge: force_n and offset_m are then the previous answer, held"""


def achieved_wrench(sites: list[ContactSite], force_n: np.ndarray, offset_m: np.ndarray) -> np.ndarray:
    """[sum F_i n_i; sum r_i x F_i n_i] in the object frame. (3,)"""
    fx = fy = m = 0.0  # summed in site order, in plain floats: a numpy call per term cost 5 us each
    forces, offsets = np.asarray(force_n, float).tolist(), np.asarray(offset_m, float).tolist()
    for site, f, d in zip(sites, forces, offsets, strict=True):
        (p0, p1), (n0, n1), (t0, t1) = (
            site.nominal_point.tolist(),
            site.normal.tolist(),
            site.tangent.tolist(),
        )
        r0, r1 = p0 + d * t0, p1 + d * t1
        fx += f * n0
        fy += f * n1
        m += f * (r0 * n1 - r1 * n0)
    return np.array([fx, fy, m])


@dataclass(frozen=True, slots=True)
class _Layout:
    """What the QP's matrices hold whatever the tick (x = [F (n), w (n), sigma (3)], or [F, sigma] with the
    offsets fixed): its size, the index of each block, and the entries that never change."""

    nx: int
    force: np.ndarray
    """(n,) indices of F"""
    lifted: np.ndarray
    """(n,) indices of w (empty with the offsets fixed)"""
    hess: np.ndarray
    eq: np.ndarray
    ineq: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    @staticmethod
    def of(n: int, lifted: bool, weights: AllocationWeights) -> _Layout:
        nw = n if lifted else 0
        nx = n + nw + 3
        force, w, slack = np.arange(n), np.arange(n, n + nw), np.arange(n + nw, nx)
        hess = np.zeros((nx, nx))
        hess[slack, slack] = 2 * weights.slack
        eq = np.zeros((3, nx))
        eq[np.arange(3), slack] = 1.0
        if lifted:
            hess[w, w] = 2 * weights.gamma3 + 1e-9
            eq[2, w] = -1.0  # the moment's - sum w_i
            ineq = np.zeros((3 * n, nx))
            ineq[n:, :n] = -0.0  # the signed zeros of -diag(d_lo), -diag(d_hi): the same matrices as ever
            ineq[force, force] = 1.0  # row i: F_i; rows n + i and 2n + i: w_i against d_lo F_i, d_hi F_i
            ineq[n + force, w] = 1.0
            ineq[2 * n + force, w] = 1.0
            lower = np.concatenate([np.zeros(2 * n), np.full(n, -1e20)])
            upper = np.concatenate([np.zeros(n), np.full(n, 1e20), np.zeros(n)])
        else:
            ineq = np.zeros((n, nx))
            ineq[force, force] = 1.0
            lower = upper = np.zeros(n)
        return _Layout(nx, force, w, hess, eq, ineq, lower, upper)


_STATUS_NAMES: dict[object, str] = {}


def _status_name(status: object) -> str:
    """proxsuite's status as its name, e.g. PROXQP_SOLVED (``str`` of the enum costs 10 us a tick)."""
    name = _STATUS_NAMES.get(status)
    if name is None:
        name = _STATUS_NAMES[status] = str(status).rsplit(".", 1)[-1]
    return name


class Allocator:
    """Solves eq. 20 each tick, warm-starting proxsuite from the previous solution of the same team size."""

    def __init__(self, weights: AllocationWeights | None = None, max_iter: int = 1000) -> None:
        self.weights = weights or AllocationWeights()
        self.max_iter = max_iter
        self._qp: proxqp.dense.QP | None = None
        self._shape = (-1, -1)
        self._layouts: dict[tuple[int, bool, AllocationWeights], _Layout] = {}

    def _layout(self, n: int, lifted: bool) -> _Layout:
        key = (n, lifted, self.weights)  # the weights too: its fixed entries hold them
        layout = self._layouts.get(key)
        if layout is None:
            layout = self._layouts[key] = _Layout.of(n, lifted, self.weights)
        return layout

    def allocate(
        self,
        sites: list[ContactSite],
        wrench_body: np.ndarray,
        previous_force_n: np.ndarray,
        previous_offset_m: np.ndarray,
        fixed_offset_m: np.ndarray | None = None,
    ) -> AllocationResult:
        """Forces and offsets for ``sites`` to produce ``wrench_body`` (3,) = [F_x, F_y, M_p], object frame.

        previous_force_n, previous_offset_m: (n,) the last tick's answer (warm start and smoothness terms);
        fixed_offset_m: (n,) or None; when given, the offsets are not decision variables (the heuristic).
        """
        start = time.perf_counter()
        n = len(sites)
        wrench_body = np.asarray(wrench_body, float)
        force = np.zeros(n)
        offset = (
            np.array(previous_offset_m, float) if fixed_offset_m is None else np.array(fixed_offset_m, float)
        )
        if not all(map(math.isfinite, wrench_body.tolist())):
            raise FieldError("wrench_body", f"must be finite, got {wrench_body}")
        active = [i for i, s in enumerate(sites) if s.in_contact and s.force_limit_n > 0]
        status, solved = "no robot in contact", True
        if active:
            a_sites = [sites[i] for i in active]
            f_prev = np.asarray(previous_force_n, float)[active]
            d_prev = np.asarray(previous_offset_m, float)[active]
            d_fixed = None if fixed_offset_m is None else np.asarray(fixed_offset_m, float)[active]
            f_a, d_a, status = self._solve(a_sites, wrench_body, f_prev, d_prev, d_fixed)
            if status != SOLVED:
                # warm-started from the last answer, proxsuite now and then ends "primal infeasible" on this
                # always-feasible problem (a contact window a few millimetres wide); a cold start solves it
                self._qp = None
                f_a, d_a, status = self._solve(a_sites, wrench_body, f_prev, d_prev, d_fixed)
            if status != SOLVED:
                self._qp = None
                f_a, d_a, status = self._solve(a_sites, wrench_body, f_prev, d_prev, d_fixed, RETRY_SCALE_N)
                self._qp = None  # the next tick starts again at the usual scale
            solved = status == SOLVED
            if not solved:  # hold the last answer, within this tick's bounds
                f_a = np.clip(f_prev, [s.force_min_n for s in a_sites], [s.force_limit_n for s in a_sites])
                d_a = d_prev if d_fixed is None else d_fixed
                self._qp = None  # its warm start came from a failed solve
            force[active] = f_a
            offset[active] = d_a
        achieved = achieved_wrench(sites, force, offset)
        return AllocationResult(
            force, offset, achieved, wrench_body - achieved, status, time.perf_counter() - start, solved
        )

    def _solve(
        self,
        sites: list[ContactSite],
        wrench: np.ndarray,
        f_prev: np.ndarray,
        d_prev: np.ndarray,
        d_fixed: np.ndarray | None,
        scale_n: float = OBJECTIVE_SCALE_N,
    ) -> tuple[np.ndarray, np.ndarray, str]:
        n, w8 = len(sites), self.weights
        lifted = d_fixed is None
        layout = self._layout(n, lifted)
        nx, iF, iw = layout.nx, layout.force, layout.lifted
        table = np.array([s.row for s in sites])  # (n, 7): ContactSite.row
        normals, arms, limits, minima = table[:, 0:2], table[:, 2], table[:, 3], table[:, 4]
        hess, eq, ineq = layout.hess.copy(), layout.eq.copy(), layout.ineq.copy()
        grad = np.zeros(layout.nx)
        grad[iF] = -2 * w8.gamma2 * f_prev
        eq[0:2, iF] = normals.T
        # 1/2 x^T H x + g^T x; the tiny diagonal keeps H positive definite when a gamma is 0
        if lifted:
            lo, hi = table[:, 5], table[:, 6]
            hess[iF, iF] = 2 * (w8.gamma1 + w8.gamma2 + w8.gamma3 * d_prev**2) + 1e-9  # the diagonals
            hess[iF, iw] = hess[iw, iF] = -2 * w8.gamma3 * d_prev
            eq[2, iF] = arms
            ineq[n + iF, iF] = -lo  # w - d_lo F >= 0
            ineq[2 * n + iF, iF] = -hi  # w - d_hi F <= 0
            l_in, u_in = layout.lower.copy(), layout.upper.copy()
            l_in[:n], u_in[:n] = minima, limits
        else:
            lo = hi = d_fixed
            hess[iF, iF] = 2 * (w8.gamma1 + w8.gamma2 + w8.gamma3 * (d_fixed - d_prev) ** 2) + 1e-9
            eq[2, iF] = arms - d_fixed
            l_in, u_in = minima, limits
        # the same minimizer at any scale of the wrench, but multipliers the tolerance can meet: unscaled,
        # a wrench hundreds of newtons out of reach (slack weight x residual ~ 1e8) ended solves at max_iter
        scale = 1.0 / max(1.0, max(map(abs, wrench.tolist())) / scale_n) ** 2
        hess, grad = scale * hess, scale * grad
        shape = (nx, len(ineq))
        if self._qp is None or self._shape != shape:
            self._qp = proxqp.dense.QP(nx, 3, len(ineq))
            self._qp.settings.eps_abs = 1e-7
            self._qp.settings.eps_rel = 0.0
            self._qp.settings.max_iter = self.max_iter
            self._qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self._qp.init(hess, grad, eq, wrench, ineq, l_in, u_in)
            self._shape = shape
        else:
            self._qp.update(hess, grad, eq, wrench, ineq, l_in, u_in)
        self._qp.solve()
        x = self._qp.results.x
        status = _status_name(self._qp.results.info.status)
        force = np.minimum(np.maximum(x[iF], minima), limits)  # np.clip, without its 10 us of overhead
        if not lifted:
            return force, d_fixed.copy(), status
        offset = np.where(force > MIN_FORCE_FOR_OFFSET_N, x[iw] / np.maximum(force, 1e-12), d_prev)
        return force, np.minimum(np.maximum(offset, lo), hi), status
