"""Level 1: the object wrench from the adaptive law of Slotine and Li (paper eq. 10-16), or the PD baseline.

With ``e = q - q_d`` (yaw wrapped), the composite error and the reference motion are (eq. 10-11)

    s = ed + lambda e,     qd_r = qd - s = qd_d - lambda e,     qdd_r = qdd_d - lambda ed,

and the control law (eq. 14) is ``tau = Y_Theta Theta_hat + Y_Psi Psi_hat - K_D s``.

Adaptation when the team cannot deliver what is asked (beyond the paper). The robots deliver
``tau - delta``: delta is what the allocation could not give (a direction no face can push, every robot at its
force limit, a robot ramped out). With the true object ``H qdd + C qd + f_k = tau - delta``, the error obeys

    H s' + (C + K_D) s = Y Theta_tilde - delta      (Y = [Y_Theta, Y_Psi], Theta_tilde = estimate - truth)

so the paper's ``V = 1/2 s^T H s + 1/2 Theta_tilde^T Gamma^-1 Theta_tilde`` gives ``V' = -s^T K_D s - s^T
delta``: along a short direction s grows and the estimates wind up; pausing adaptation instead freezes them
for good when delta never vanishes. Following the augmented error of Karason and Annaswamy (IEEE TAC 39(11),
1994), split s into what the known deficit explains and the rest: ``s_delta`` obeys the same closed loop
driven by delta alone,

    H s_delta' + (C + K_D) s_delta = -delta,    eps = s - s_delta,    H eps' + (C + K_D) eps = Y Theta_tilde,

and the estimates adapt on eps: ``Theta_hat' = -Gamma_Theta Y_Theta^T eps``, ``Psi_hat' = -Gamma_Psi Y_Psi^T
eps``. Then ``V = 1/2 eps^T H eps + 1/2 Theta_tilde^T Gamma^-1 Theta_tilde`` has ``V' = -eps^T K_D eps <= 0``
(H' - 2C skew) whatever delta is: the estimates stay bounded and keep learning from the directions the team
acts in, and s = eps + s_delta stays bounded while delta does (s_delta is a stable filter of it). With delta =
0 this is the paper's law. The filter runs on the estimates (H_hat, C_hat), so the mismatch (H - H_hat)
s_delta' enters eps as a disturbance proportional to the deficit's rate; the projection and the dead zone keep
it bounded.

Also beyond the paper: the estimates are projected onto physical bounds after every step (clipping is the
exact projection for a diagonal Gamma, so it keeps V' <= 0), and adaptation stops inside a dead zone
``|eps| <= dead_zone`` and fades in continuously outside it, so measurement noise does not drift them.

Directions the team cannot act in. A team on one face cannot push sideways, and static friction holds the
object whatever is missing there. The estimates learn only from ``P eps``, P the projector onto the wrench
directions the pushing robots span (their normals, and the moment while any of them can slide its contact
point): what the team cannot act on, it cannot learn from. With P = I (robots on faces that span the plane,
which the scenario checks ask for) the argument above is exact; with P != I the cross term
``Theta_tilde^T Y^T (I - P) eps`` is not cancelled, and boundedness rests on the projection onto the bounds.

Friction. The Coulomb and viscous terms are evaluated at ``qd_b = friction_velocity(qd, qd_r)``: the measured
velocity while the object slides, where ``Y_Psi(qd) Psi`` is the true friction and the argument above holds,
and the reference velocity qd_r as it comes to rest, where ``Y_Psi(qd)`` vanishes exactly when static
friction must be broken: there the estimate grows while the object is held against the push, a lower bound
on mu m g. Along qd_r alone (desired compensation) the Coulomb force would point at the target even while
sliding: when the object lags sideways that direction turns toward a side no face can push, and the share
along the path falls below the sliding force (push_line would end 0.25 m behind).

Static friction (beyond the paper's model, which has only sliding friction). At rest friction holds whatever
it is given, up to mu m g. The filter carries its stiffness D_hat (``object_model.friction_damping``: stiff at
rest, and while sliding stiff only across the motion), so a resting object explains none of a deficit, eps
keeps the error, and the friction estimates rise until the push breaks the object away. At rest they stop
rising once the friction force they ask for (Coulomb and viscous, along the direction it is compensated in)
reaches the largest force the pushing robots can give together along it (``capacity``): beyond that no push
can test them. Without that bound a stalled team winds them up without limit: in heavy_join two 36 N robots
stalled against an 18 kg box take the Coulomb estimate to 940 N (true 88 N), ask the QP for 600 N, and the
error still grows after the third robot joins. The bound is on the Coulomb and viscous terms together: on one
alone, the other winds up. Without the stiffness the deficit would explain the stall, and the estimates would
stop at the force given even where the team could push harder. And at rest the friction estimates do not fall
(a falling step is scaled by ``1 - b / (|v| + b)``): an object stopped past its target and asked to be pulled
back would otherwise teach the law that its friction had vanished. The bound and the asymmetry depart from the
argument above, which holds while the object slides.

Arrival at rest (beyond the paper). Four things keep an object from coming to rest at its target.
- A small error asks for a small breakaway force. At rest the Coulomb column is evaluated at qd_r = -lambda e,
  smoothed over a boundary layer: over 0.02 m/s it asked 0.45 of the breakaway force at e = 0.01 m, so the
  object stopped short and its estimate wound up to twice the truth before it broke away and slid past. At
  rest the layer is ``STICTION_LAYER`` (0.004 m/s: the whole force beyond about 0.01 m,
  :func:`coulomb_layers`), and the estimate rises no higher than what breaks the object away: static
  friction is the same force whatever the error, and the layer (the sign function's boundary layer of
  sliding control) keeps it from chattering about the target.
- The breakaway force asked along a direction no robot pushes. A resting object moves only along the force
  beyond static friction; with qd_r pointing partly across the faces pushed on, the push along them fell short
  of breaking it away. At rest the Coulomb term points along P qd_r (:func:`friction_velocity`), and the share
  across is asked in proportion to how much of qd_r points there (:func:`breakaway_across`): the allocation
  cannot give it, and its residual tells the face rule a push from another side is needed.
- A large error closed fast. With qd_r = qd_d - lambda e, an object 0.4 m off at rest is asked to close it at
  0.4 m/s; the robots' lag then carries it past the target, where a team on one face cannot pull it back. The
  reference saturates the error along the object's axes (:func:`saturated_error`): ``qd_r = qd_d - lambda
  sigma(e)`` with ``sigma = L tanh(e / L)`` per axis, exact derivative in qdd_r. The argument above holds for
  any smooth qd_r with its exact qdd_r, so s still converges, and s = 0 gives ``ed = -lambda sigma(e)``,
  which closes each axis' error at most at lambda L.
- Friction compensated past the target. While the object slides, the sliding friction is compensated along
  its velocity, so an object that slides onto its target, or runs ahead of a path that slows, is carried on
  until the feedback outweighs a whole sliding force: 3-8 cm past the goal on the random courses, where a
  team on one face cannot pull it back. The sliding columns are weighted by :func:`carried_weight`: in full
  while qd_r points along the motion, none once it points back, so friction, the one brake a pushing team
  always has, stops the object.

Identifiability: the mass column is driven by the reference acceleration, the Coulomb column by the
direction of motion. At constant velocity only the sliding force (mu m g, loads included) and its moment are
excited; m_hat moves only while the path accelerates. Tracking does not need the estimates to converge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from coordinator.object_model import (
    COULOMB_LAYER_MPS,
    COULOMB_LAYER_RPS,
    N_PSI,
    N_THETA,
    coriolis_matrix,
    friction_damping,
    friction_regressor,
    inertia_matrix,
    regressor,
)
from protocol.errors import FieldError
from protocol.geometry import rotation
from protocol.trajectory import TrajectorySample


def _positive_vector(name: str, values: tuple[float, ...], n: int) -> None:
    if len(values) != n or not all(math.isfinite(v) and v > 0 for v in values):
        raise FieldError(name, f"expected {n} finite numbers > 0, got {values}")


@dataclass(frozen=True, slots=True)
class AdaptiveGains:
    """Gains of the object controller (SI units: lambda 1/s, K_D N s/m and N m s)."""

    lambda_per_s: float = 1.0
    k_d: tuple[float, float, float] = (40.0, 40.0, 120.0)
    """(N s/m, N s/m, N m s/rad). The yaw entry is the stiffer: a yaw error turns the push off the path, and
    the object drifts across it at v e_yaw, which no push from the same face gives back. Until the moment
    estimates learn the COM, the sliding force's moment is off by about F dr (an 80 N sliding force and a COM
    0.1 m off the centroid: 8 N m), held by a yaw error of about F dr / (lambda K_D) (docs/adaptation.md)"""
    gamma_theta: tuple[float, float, float, float] = (4.0, 0.5, 0.5, 1.0)
    gamma_psi: tuple[float, ...] = (60.0, 10.0, 20.0, 5.0, 20.0, 20.0)
    dead_zone: float = 0.01
    """|eps| below which the estimates are frozen (m/s-like units of s)"""
    error_limit: tuple[float, float] = (0.25, 0.25)
    """(m, rad) the position and yaw errors beyond which the reference velocity stops growing: an error is
    closed at most at lambda times these (:func:`composite_error`)"""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lambda_per_s) and self.lambda_per_s > 0):
            raise FieldError("lambda_per_s", f"must be > 0, got {self.lambda_per_s}")
        _positive_vector("k_d", self.k_d, 3)
        _positive_vector("gamma_theta", self.gamma_theta, N_THETA)
        _positive_vector("gamma_psi", self.gamma_psi, N_PSI)
        if not (math.isfinite(self.dead_zone) and self.dead_zone >= 0):
            raise FieldError("dead_zone", f"must be >= 0, got {self.dead_zone}")
        if len(self.error_limit) != 2 or not all(not math.isnan(v) and v > 0 for v in self.error_limit):
            raise FieldError("error_limit", f"expected 2 numbers > 0 (inf: no limit), got {self.error_limit}")


@dataclass(frozen=True, slots=True)
class ParameterBounds:
    """Physical bounds the estimates are projected onto: m > 0, I_p > 0, dissipative friction parameters >= 0
    (the friction moment's two parameters mu g m r_p are signed)."""

    theta_lo: tuple[float, float, float, float] = (0.5, -60.0, -60.0, 0.02)
    theta_hi: tuple[float, float, float, float] = (300.0, 60.0, 60.0, 400.0)
    psi_lo: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, -500.0, -500.0)
    psi_hi: tuple[float, ...] = (3000.0, 500.0, 300.0, 300.0, 500.0, 500.0)

    def __post_init__(self) -> None:
        if not (self.theta_lo[0] > 0 and self.theta_lo[3] > 0):
            raise FieldError("theta_lo", f"mass and inertia bounds must be > 0, got {self.theta_lo}")
        if not all(lo < hi for lo, hi in zip(self.theta_lo, self.theta_hi, strict=True)):
            raise FieldError("theta_hi", "every upper bound must exceed its lower bound")
        if len(self.psi_lo) != N_PSI or len(self.psi_hi) != N_PSI:
            raise FieldError("psi_hi", f"psi_lo and psi_hi need {N_PSI} numbers each")
        if not all(lo < hi for lo, hi in zip(self.psi_lo, self.psi_hi, strict=True)):
            raise FieldError("psi_hi", "every upper bound must exceed its lower bound")
        if any(lo < 0 for lo in self.psi_lo[:4]):
            raise FieldError("psi_lo", f"the dissipative parameters' bounds must be >= 0, got {self.psi_lo}")

    def project(self, theta: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.clip(theta, self.theta_lo, self.theta_hi), np.clip(psi, self.psi_lo, self.psi_hi)


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """One tick of level 1."""

    wrench: np.ndarray
    """(3,) tau = [F_x, F_y, M_p]: world-frame force (N) and moment about p (N m)"""
    composite_error: np.ndarray
    """(3,) s"""
    adaptation_error: np.ndarray
    """(3,) eps = s - s_delta: the part of s the deficit does not explain, which the estimates adapt on"""
    theta_hat: np.ndarray
    """(4,) [m, m r_x, m r_y, I_p] estimate (after this tick's adaptation)"""
    psi_hat: np.ndarray
    """(6,) friction estimate"""


def tracking_error(q: np.ndarray, qd: np.ndarray, desired: TrajectorySample) -> tuple[np.ndarray, np.ndarray]:
    """e = q - q_d with the yaw difference wrapped to [-pi, pi), and ed = qd - qd_d. (3,), (3,)"""
    e = q - desired.q
    e[2] = math.remainder(e[2], 2 * math.pi)
    return e, qd - desired.qd


def saturated_error(
    e: np.ndarray, ed: np.ndarray, limit: tuple[float, float], yaw: float, yaw_rate: float
) -> tuple[np.ndarray, np.ndarray]:
    """``sigma(e)`` and its rate for the errors e, ed (3,), ``limit = (L, L_w)`` (m, rad). Each (3,).

    The planar error is saturated along the object's own axes (``yaw``, rad): with ``e_b = R^T e[:2]``,
    ``sigma[:2] = R sat_L(e_b)``, ``sat_L(x) = L tanh(x / L)`` for each axis, so an error across a face the
    team cannot push on does not shrink the part along one it can; the yaw ``sigma[2] = sat_Lw(e[2])``. The
    rate is the exact time derivative (``yaw_rate``, rad/s, turns the axes): ``w S sigma[:2] + R sat'(e_b)
    R^T (ed[:2] - w S e[:2])``, S the quarter turn. Linear (sigma = e) well inside the limits and for
    infinite ones.
    """
    limit_m, limit_rad = limit
    sigma, rate = e.copy(), ed.copy()
    if math.isfinite(limit_m):
        rot = rotation(yaw)
        e_b = rot.T @ e[:2]
        turn = np.array([-e[1], e[0]])  # S e
        sigma[:2] = rot @ (limit_m * np.tanh(e_b / limit_m))
        slope = 1.0 / np.cosh(e_b / limit_m) ** 2
        along = rot @ (slope * (rot.T @ (ed[:2] - yaw_rate * turn)))
        rate[:2] = yaw_rate * np.array([-sigma[1], sigma[0]]) + along
    if math.isfinite(limit_rad):
        sigma[2] = limit_rad * math.tanh(e[2] / limit_rad)
        rate[2] = ed[2] / math.cosh(e[2] / limit_rad) ** 2
    return sigma, rate


def composite_error(
    q: np.ndarray,
    qd: np.ndarray,
    desired: TrajectorySample,
    lambda_per_s: float,
    error_limit: tuple[float, float] = (math.inf, math.inf),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s, qd_r and qdd_r for measured ``q``, ``qd`` (3,). Each (3,).

    With the error saturated to ``sigma(e)`` along the object's axes (:func:`saturated_error`;
    ``error_limit`` (m, rad), infinite for the paper's eq. 10-11): ``s = ed + lambda sigma(e)``, ``qd_r = qd_d
    - lambda sigma(e)``, ``qdd_r = qdd_d - lambda sigma(e)'``. The reference velocity that closes an error is
    then at most lambda L along each axis (m/s, rad/s) however large the error, and s -> 0 still gives ``ed =
    -lambda sigma(e)``, along which each component of the error in the object's axes falls to 0 (e_b .
    sat(e_b) > 0: |e_b| decreases, up to the axes' turning, which vanishes with the yaw error).
    """
    e, ed = tracking_error(q, qd, desired)
    sigma, rate = saturated_error(e, ed, error_limit, float(q[2]), float(qd[2]))
    s = ed + lambda_per_s * sigma
    return s, qd - s, desired.qdd - lambda_per_s * rate


FRICTION_BLEND_MPS = 0.03
"""the speed of p below which friction is compensated along qd_r rather than along qd (m/s)"""


INITIAL_MASS_KG, INITIAL_INERTIA = 2.0, 0.3
"""Theta_hat's mass (kg) and yaw inertia about the COM (kg m^2) before any learning"""


def rest_weight(qd: np.ndarray, blend_mps: float = FRICTION_BLEND_MPS) -> float:
    """``b / (|v| + b)``, v = qd[:2]: 1 at rest, toward 0 as the object slides faster than b (m/s)."""
    return blend_mps / (float(np.hypot(qd[0], qd[1])) + blend_mps)


def _planar_unit(direction: np.ndarray) -> np.ndarray:
    """The unit vector along ``direction``'s first two entries; zeros when it has none. (2,)"""
    v = np.asarray(direction, float)[:2]
    norm = float(np.hypot(v[0], v[1]))
    return v / norm if norm > 1e-12 else np.zeros(2)


def compensated_n(y_psi: np.ndarray, psi: np.ndarray, direction: np.ndarray) -> float:
    """The friction force ``Y_Psi psi`` asks for along ``direction`` (its first two entries), N."""
    return float((y_psi[:2] @ psi) @ _planar_unit(direction))


def team_capacity(capacity: np.ndarray, direction: np.ndarray) -> float:
    """The largest force the robots can give together along ``direction`` (its first two entries, world),
    N: ``sum_i max(0, f_i . u)`` for their largest forces f_i (k, 2); 0 for no robot or no direction."""
    forces = np.asarray(capacity, float).reshape(-1, 2)
    return float(np.maximum(forces @ _planar_unit(direction), 0.0).sum())


STICTION_LAYER = 0.004
"""the boundary layer (m/s, rad/s) of the Coulomb terms at rest, on the reference velocity lambda sigma(e):
the breakaway force is asked in full for errors beyond about 0.01 m or 0.01 rad (lambda = 1 1/s)"""


def coulomb_layers(qd: np.ndarray) -> tuple[float, float]:
    """The Coulomb terms' boundary layers at ``qd`` (3,): ``COULOMB_LAYER_MPS`` and ``_RPS`` while the object
    slides, blended by :func:`rest_weight` to ``STICTION_LAYER`` at rest. (m/s, rad/s)"""
    rest = rest_weight(qd)
    return (
        COULOMB_LAYER_MPS + rest * (STICTION_LAYER - COULOMB_LAYER_MPS),
        COULOMB_LAYER_RPS + rest * (STICTION_LAYER - COULOMB_LAYER_RPS),
    )


def friction_velocity(
    qd: np.ndarray,
    qd_r: np.ndarray,
    reachable: np.ndarray | None = None,
    blend_mps: float = FRICTION_BLEND_MPS,
) -> np.ndarray:
    """The velocity the friction regressor is evaluated at: ``qd + b / (|v| + b) P qd_r``, v = qd[:2]. (3,)

    Sliding (|v| >> b) it is the measured velocity, so ``Y_Psi Psi`` is the true friction and V' = -s^T K_D s
    holds; at rest it is the part of qd_r the team can push along (``reachable``: P (3, 3), None for all of
    it), which points toward the target and so asks for the breakaway force where a push can break the object
    away: a resting object moves only along the force beyond static friction, so a breakaway force asked
    across a face nobody pushes on would be missing from the push that can move it. In between it blends
    continuously, so the compensation does not switch.
    """
    toward = qd_r if reachable is None else np.asarray(reachable, float) @ qd_r
    return qd + rest_weight(qd, blend_mps) * toward


CARRY_LAYER_MPS = 0.01
"""how far (m/s) the reference velocity must point along the motion for the sliding friction to be
compensated in full while the object slides (:func:`carried_weight`)"""

SLIDING_COLUMNS = [0, 1, 4, 5]
"""Y_Psi's columns of the sliding force: Coulomb and viscous, and the Coulomb force's moment about p"""


def carried_weight(qd: np.ndarray, qd_r: np.ndarray, layer_mps: float = CARRY_LAYER_MPS) -> float:
    """How much of the sliding friction the law compensates: ``r + (1 - r) clip(u . qd_r / layer, 0, 1)``,
    r = :func:`rest_weight`, u the unit vector of the measured velocity v = qd[:2], qd_r (3,).

    While the object slides the compensation carries it on, which helps only while the reference motion goes
    its way: 1 while ``qd_r`` points along v by at least ``layer_mps``, falling to 0 where it stops pointing
    there. An object that reaches its target (qd_d = 0, qd_r = -lambda sigma(e)) or runs ahead of a slowing
    reference is then braked by the friction itself, the one brake a team that can only push always has.
    Leaving friction uncompensated keeps ``V' <= -s^T K_D s``: where the weight is below 1, ``u . qd_r <
    layer``, so the friction left, along -u, does work ``-(1 - w) f . s <= 0`` on s = qd - qd_r for |v| beyond
    the layer. At rest (r -> 1) the breakaway force is asked as before.
    """
    rest = rest_weight(qd)
    v = np.asarray(qd, float)[:2]
    along = float(_planar_unit(v) @ np.asarray(qd_r, float)[:2])
    return rest + (1.0 - rest) * min(1.0, max(0.0, along / layer_mps))


def breakaway_across(qd: np.ndarray, qd_r: np.ndarray, reachable: np.ndarray, layer_mps: float) -> np.ndarray:
    """The Coulomb column's share across the faces pushed on (planar, world; (2,)): ``b / (|v| + b) (I - P)
    qd_r / sqrt(|qd_r|^2 + layer^2)``, P ``reachable`` (3, 3).

    With the breakaway force asked in full along ``P qd_r`` (:func:`friction_velocity`), this asks the rest of
    the breakaway force the reference velocity points at, in the share it points across the faces: no robot
    gives it, and the allocation's residual, which tells the face rule that a push from another side is
    needed, holds it in proportion to how much of the error lies across (a small error across beside a
    large one along a face asks little). Zero once the object slides, and when P = I.
    """
    across = (qd_r - reachable @ qd_r)[:2]
    v_r = qd_r[:2]
    return rest_weight(qd) * across / math.sqrt(float(v_r @ v_r) + layer_mps**2)


def nominal_inertia(theta: np.ndarray, q: np.ndarray) -> np.ndarray:
    """H(q) of the estimate ``theta`` (4,), made positive definite: I_p >= m |rho|^2 (I_G >= 0) plus a margin.
    (3, 3). The estimates are projected box-wise, which alone does not keep H_hat invertible."""
    m = float(theta[0])
    floor = float(theta[1] ** 2 + theta[2] ** 2) / m + 0.01 * m
    return inertia_matrix(np.array([m, theta[1], theta[2], max(float(theta[3]), floor)]), q)


@dataclass(slots=True)
class AdaptiveController:
    """The adaptive object controller; ``theta_hat``/``psi_hat`` and ``s_delta`` are its state."""

    gains: AdaptiveGains = field(default_factory=AdaptiveGains)
    bounds: ParameterBounds = field(default_factory=ParameterBounds)
    theta_hat: np.ndarray = field(
        default_factory=lambda: np.array([INITIAL_MASS_KG, 0.0, 0.0, INITIAL_INERTIA])
    )
    psi_hat: np.ndarray = field(default_factory=lambda: np.zeros(N_PSI))
    s_delta: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) the part of s that the deficits delivered so far explain"""
    r_prior: tuple[float, float] = (0.0, 0.0)
    """r_p assumed for the centre of pressure before any learning: p minus the footprint's centroid, body
    frame, m (see object_model); known from the outline, not the truth"""

    @classmethod
    def with_centroid_prior(
        cls, gains: AdaptiveGains, footprint_about_p: tuple[float, ...]
    ) -> AdaptiveController:
        """A controller that assumes the COM under the centroid of ``footprint_about_p`` (x0, x1, y0, y1):
        in Theta_hat's initial moments and in the friction's centre of pressure."""
        x0, x1, y0, y1 = footprint_about_p
        r_x, r_y = -0.5 * (x0 + x1), -0.5 * (y0 + y1)
        m = INITIAL_MASS_KG
        theta = np.array([m, m * r_x, m * r_y, INITIAL_INERTIA + m * (r_x * r_x + r_y * r_y)])
        return cls(gains, theta_hat=theta, r_prior=(r_x, r_y))

    def __post_init__(self) -> None:
        self.theta_hat, self.psi_hat = self.bounds.project(
            np.asarray(self.theta_hat, float), np.asarray(self.psi_hat, float)
        )

    def step(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        desired: TrajectorySample,
        dt_s: float,
        deficit: np.ndarray | None = None,
        reachable: np.ndarray | None = None,
        capacity: np.ndarray | None = None,
    ) -> ControlOutput:
        """The wrench for this tick (eq. 14), then one explicit Euler step of the adaptation on P eps.

        ``deficit`` (3,): delta over the last ``dt_s``, the wrench asked at the previous tick minus what the
        team delivered of it, world frame (N, N, N m); None or zeros when all was delivered. s_delta takes one
        implicit Euler step of ``H_hat s_delta' + (C_hat + K_D + D_hat) s_delta = -delta`` (stable at
        any dt_s). ``reachable`` (3, 3): P. ``capacity`` (k, 2): each pushing robot's largest force, world
        frame (N; its push direction times its limit), which bounds the friction estimates' growth at rest.
        """
        g = self.gains
        s, qd_r, qdd_r = composite_error(q, qd, desired, g.lambda_per_s, g.error_limit)
        y_theta = regressor(q, qd, qd_r, qdd_r)  # (3, 4)
        friction_at = friction_velocity(qd, qd_r, reachable)
        layers = coulomb_layers(qd)
        # (3, 6): the compensation and the adaptation
        y_psi = friction_regressor(q, friction_at, self.r_prior, *layers)
        y_psi[:, SLIDING_COLUMNS] *= carried_weight(qd, qd_r)
        if reachable is not None:
            y_psi[:2, 0] += breakaway_across(qd, qd_r, np.asarray(reachable, float), layers[0])
        k_d = np.asarray(g.k_d)
        wrench = y_theta @ self.theta_hat + y_psi @ self.psi_hat - k_d * s
        h_hat = nominal_inertia(self.theta_hat, q)
        delta = np.zeros(3) if deficit is None else np.asarray(deficit, float)
        loop = coriolis_matrix(self.theta_hat, q, qd) + np.diag(k_d) + friction_damping(qd, self.psi_hat)
        self.s_delta = np.linalg.solve(h_hat + dt_s * loop, h_hat @ self.s_delta - dt_s * delta)
        eps = s - self.s_delta
        learn = eps if reachable is None else np.asarray(reachable, float) @ eps
        norm = float(np.linalg.norm(learn))
        if norm > g.dead_zone:
            scale = dt_s * (1.0 - g.dead_zone / norm)  # continuous at the dead zone's edge
            theta = self.theta_hat - scale * np.asarray(g.gamma_theta) * (y_theta.T @ learn)
            psi_step = -scale * np.asarray(g.gamma_psi) * (y_psi.T @ learn)
            # at rest an object says only that friction holds what it is given: its estimates do not fall
            rest = rest_weight(qd)
            psi_step[:4] = np.where(psi_step[:4] < 0, (1.0 - rest) * psi_step[:4], psi_step[:4])
            if capacity is not None and compensated_n(y_psi, self.psi_hat, friction_at) >= team_capacity(
                capacity, friction_at
            ):  # nor rise once they ask for more than the team can push
                psi_step[:2] = np.where(psi_step[:2] > 0, (1.0 - rest) * psi_step[:2], psi_step[:2])
            self.theta_hat, self.psi_hat = self.bounds.project(theta, self.psi_hat + psi_step)
        return ControlOutput(wrench, s, eps, self.theta_hat.copy(), self.psi_hat.copy())


@dataclass(slots=True)
class PDController:
    """The paper's baseline: level 1 is ``tau = -K_D s`` only, no model and no adaptation, with the paper's s
    (eq. 10: the error unsaturated, whatever ``gains.error_limit`` says)."""

    gains: AdaptiveGains = field(default_factory=AdaptiveGains)

    def step(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        desired: TrajectorySample,
        dt_s: float,
        deficit: np.ndarray | None = None,
        reachable: np.ndarray | None = None,
        capacity: np.ndarray | None = None,
    ) -> ControlOutput:
        s, _, _ = composite_error(q, qd, desired, self.gains.lambda_per_s)
        return ControlOutput(-np.asarray(self.gains.k_d) * s, s, s, np.zeros(N_THETA), np.zeros(N_PSI))
