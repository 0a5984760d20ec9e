"""The planar rigid-object model about the reference point p (paper eq. 3-6) and its linear parametrisation.

Configuration ``q = [x_p, y_p, theta]``; ``r_p`` is the body-frame vector from the COM to p (COM = p - R r_p);
``rho = R r_p``. With parameters ``Theta = [m, m r_x, m r_y, I_p]`` (I_p: inertia about p):

    H(q) = [[m, 0, m rho_y], [0, m, -m rho_x], [m rho_y, -m rho_x, I_p]]
    C(q, qd) = m w [[0, 0, rho_x], [0, 0, rho_y], [0, 0, 0]]      (w = thetad; so C qd = m w^2 [rho; 0])

This C makes Hdot - 2C skew-symmetric, which the stability proof (eq. 17-19) needs, and ``H qdd_r + C qd_r =
Y_Theta(q, qd, qd_r, qdd_r) Theta`` (eq. 12). The friction wrench ``f_k = Y_Psi Psi`` (eq. 13) is linear in
``Psi = [mu m g, b_v, tau_c, b_w, mu g m r_x, mu g m r_y]``: smoothed Coulomb and viscous force against the
velocity of p, Coulomb and viscous torque against the yaw rate (these four >= 0), and the moment about p of
the sliding force. The ground pushes back under the COM, not at p: for a flat-bottomed rigid object the centre
of pressure lies below the COM, so the force ``-mu m g u`` (u the unit velocity) acts at ``p - rho`` and its
moment about p is ``mu g (m rho) x u``; the pushers must supply its opposite, ``mu g (u x m rho)``, linear in
the two signed parameters ``mu g m r_p`` (body frame). Without these columns a reference point far from the
COM leaves a moment that no parameter can explain, and the controller turns the object the wrong way while it
slides. Before any learning the COM is assumed under the footprint's centroid (``r_prior``, what the outline
says): the Coulomb column carries that moment, and the two signed parameters learn only how far the COM lies
off the centroid (at most 35 % of the half-size in the random scenarios, where p may lie anywhere on the
object). Learning the whole lever from zero, a reference point 0.5 m off the centroid turned the object
0.36 rad off its path while the moment estimate caught up (random pusher scenario 20).
"""

from __future__ import annotations

import math

import numpy as np

N_THETA = 4
N_PSI = 6
COULOMB_LAYER_MPS, COULOMB_LAYER_RPS = 0.02, 0.05
"""the speed of p (m/s) and the yaw rate (rad/s) over which the Coulomb force and torque are smoothed from
one direction to the other: a boundary layer, so the compensation does not chatter as the velocity turns"""


def rho(theta: np.ndarray, yaw: float) -> np.ndarray:
    """R(yaw) r_p in the world from Theta = [m, m r_x, m r_y, I_p]. (2,)"""
    c, s = math.cos(yaw), math.sin(yaw)
    rx, ry = theta[1] / theta[0], theta[2] / theta[0]
    return np.array([c * rx - s * ry, s * rx + c * ry])


def inertia_matrix(theta: np.ndarray, q: np.ndarray) -> np.ndarray:
    """H(q) of eq. 6 for parameters ``theta`` (4,) at configuration ``q`` (3,). (3, 3)"""
    m, i_p = theta[0], theta[3]
    rx, ry = rho(theta, q[2])
    return np.array([[m, 0.0, m * ry], [0.0, m, -m * rx], [m * ry, -m * rx, i_p]])


def coriolis_matrix(theta: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """C(q, qd), the choice with Hdot - 2C skew-symmetric. (3, 3)"""
    m = theta[0]
    rx, ry = rho(theta, q[2])
    c = np.zeros((3, 3))
    c[0, 2], c[1, 2] = m * qd[2] * rx, m * qd[2] * ry
    return c


def regressor(q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray, qdd_r: np.ndarray) -> np.ndarray:
    """Y_Theta with ``Y_Theta Theta = H qdd_r + C qd_r`` (eq. 12). All inputs (3,). (3, 4)"""
    c, s = math.cos(q[2]), math.sin(q[2])
    w, w_r, a_r = qd[2], qd_r[2], qdd_r[2]
    xdd, ydd = qdd_r[0], qdd_r[1]
    return np.array(
        [
            [xdd, s * a_r + c * w * w_r, c * a_r - s * w * w_r, 0.0],
            [ydd, -c * a_r + s * w * w_r, s * a_r + c * w * w_r, 0.0],
            [0.0, s * xdd - c * ydd, c * xdd + s * ydd, a_r],
        ]
    )


def friction_regressor(
    q: np.ndarray,
    qd: np.ndarray,
    r_prior: tuple[float, float] = (0.0, 0.0),
    eps_v: float = COULOMB_LAYER_MPS,
    eps_w: float = COULOMB_LAYER_RPS,
) -> np.ndarray:
    """Y_Psi with ``f_k = Y_Psi Psi`` (eq. 13): the resisting wrench the pushers must overcome at q. (3, 6)

    Columns: Coulomb force along u = v/sqrt(|v|^2 + eps_v^2), with its moment about p were it to act at the
    assumed centre of pressure ``p - R r_prior``; viscous force along v; Coulomb torque tanh(w / eps_w);
    viscous torque w; and the moment of the Coulomb force about p from where the COM lies off that assumed
    point, ``u x R e_x`` and ``u x R e_y`` (a x b = a_x b_y - a_y b_x), so Psi[4:6] = mu g m (r_p - r_prior).
    v is the velocity of p (m/s), w the yaw rate (rad/s); r_prior (body frame, m) is known, not learnt.
    """
    v = qd[:2]
    unit = v / math.sqrt(float(v @ v) + eps_v**2)
    c, s = math.cos(q[2]), math.sin(q[2])
    arm_x, arm_y = unit[0] * s - unit[1] * c, unit[0] * c + unit[1] * s
    return np.array(
        [
            [unit[0], v[0], 0.0, 0.0, 0.0, 0.0],
            [unit[1], v[1], 0.0, 0.0, 0.0, 0.0],
            [r_prior[0] * arm_x + r_prior[1] * arm_y, 0.0, math.tanh(qd[2] / eps_w), qd[2], arm_x, arm_y],
        ]
    )


def friction_damping(
    qd: np.ndarray, psi: np.ndarray, eps_v: float = COULOMB_LAYER_MPS, eps_w: float = COULOMB_LAYER_RPS
) -> np.ndarray:
    """The dissipative part of d(Y_Psi(qd) Psi)/d qd: how much more the friction resists a small change of
    velocity at qd. (3, 3), symmetric positive semi-definite for psi[:4] >= 0.

    Coulomb: ``mu m g (I - v v^T / (|v|^2 + eps_v^2)) / sqrt(|v|^2 + eps_v^2)``: stiff at rest (static
    friction holds a resting object against small forces), and while sliding stiff only across the motion (a
    sideways force turns the velocity; along it, Coulomb friction does not grow with speed). Plus the viscous
    terms and the Coulomb torque's slope. The moment columns (signed) are left out.
    """
    v = qd[:2]
    root = math.sqrt(float(v @ v) + eps_v**2)
    damping = np.zeros((3, 3))
    damping[:2, :2] = psi[0] * (np.eye(2) - np.outer(v, v) / root**2) / root + psi[1] * np.eye(2)
    damping[2, 2] = psi[2] / (eps_w * math.cosh(qd[2] / eps_w) ** 2) + psi[3]
    return damping


def sliding_parameters(
    sliding_force_n: float, theta: np.ndarray, r_prior: tuple[float, float] = (0.0, 0.0)
) -> np.ndarray:
    """Psi of pure Coulomb friction with ``mu m g = sliding_force_n`` under the COM of ``theta``, for the
    regressor with the assumed centre of pressure ``r_prior``. (6,)"""
    scale = sliding_force_n / theta[0]  # mu g
    return np.array([sliding_force_n, 0.0, 0.0, 0.0, scale * (theta[1] - theta[0] * r_prior[0]),
                     scale * (theta[2] - theta[0] * r_prior[1])])  # fmt: skip


def true_parameters(mass_kg: float, com_to_p: tuple[float, float], inertia_com: float) -> np.ndarray:
    """Theta of a body with mass m, body-frame COM-to-p vector r_p and yaw inertia I_G about its COM. (4,)"""
    rx, ry = com_to_p
    return np.array([mass_kg, mass_kg * rx, mass_kg * ry, inertia_com + mass_kg * (rx * rx + ry * ry)])
