"""Leg control at the control rate: stance legs apply the MPC's forces, swing legs track their trajectory.

Stance:  tau = J^T (-f) + tau_bias + D dq_ref
Swing:   tau = J^T (Kp (p_des - p) + Kd (v_des - v)) + tau_bias + D dq_ref
With J the foot Jacobian in world axes (3, 3) per leg, tau_bias the leg's gravity and Coriolis torques and D
the joints' passive damping (2 N m s/rad on an A1's hip and knee: uncompensated, it drags the stance legs and
pitches the trunk nose-down by about 0.1 rad at 0.3 m/s). ``DampingReference`` says at which joint velocity
dq_ref the damping is compensated: the measured one, or the one the commanded motion needs (a planted foot's
``J^-1 u``, u its velocity relative to the trunk under the commanded trunk velocity and yaw rate; a swing
foot's dq_des). The measured one is positive velocity feedback: exact when the command acts at once, but
held over a decision with any more actuation delay it topples the robot (docs/a1.md, "Actuation delay").
The motor's own PD (at its faster rate) adds joint damping toward the joint velocity that realises v_des.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import NamedTuple

import numpy as np

from protocol.errors import FieldError


class DampingReference(Enum):
    """The joint velocity at which the leg control compensates the joints' passive damping."""

    MEASURED = "measured"
    """the joints' measured velocity: exact, for a command that acts on the state it was decided on (strict
    or pipelined lockstep, one tick late at most)"""
    COMMANDED = "commanded"
    """the velocity the commanded motion needs: a feed-forward, which no actuation delay destabilises (a
    real-time team's commands act a few ticks late)"""


@dataclass(frozen=True, slots=True)
class LegGains:
    """Cartesian swing gains (N/m, N s/m, world axes x, y, z) and the motors' joint damping (N m s/rad)."""

    swing_kp: tuple[float, float, float] = (600.0, 600.0, 600.0)
    swing_kd: tuple[float, float, float] = (10.0, 10.0, 10.0)
    swing_joint_kd: float = 0.5
    stance_joint_kd: float = 0.0
    fallen_joint_kd: float = 1.0
    damping_at: DampingReference = DampingReference.MEASURED

    def __post_init__(self) -> None:
        for name in ("swing_kp", "swing_kd"):
            if len(getattr(self, name)) != 3 or min(getattr(self, name)) < 0:
                raise FieldError(name, f"must be 3 numbers >= 0, got {getattr(self, name)}")
        for name in ("swing_joint_kd", "stance_joint_kd", "fallen_joint_kd"):
            if getattr(self, name) < 0:
                raise FieldError(name, f"must be >= 0, got {getattr(self, name)}")


class LegCommand(NamedTuple):
    """A LowCmd-like command for the 12 motors (legs FR, FL, RR, RL x abduction, hip, knee)."""

    q: np.ndarray
    """(12,) rad"""
    dq: np.ndarray
    """(12,) rad/s"""
    kp: np.ndarray
    """(12,) N m/rad"""
    kd: np.ndarray
    """(12,) N m s/rad"""
    tau: np.ndarray
    """(12,) N m"""


def _rows(x: np.ndarray | Sequence[Sequence[float]]) -> list:
    """Nested Python floats of an array, or the sequence itself (legs are read element by element)."""
    return x.tolist() if isinstance(x, np.ndarray) else x


def leg_command(
    stance: np.ndarray | Sequence[bool],
    forces: np.ndarray,
    foot_pos: np.ndarray,
    foot_vel: np.ndarray,
    foot_pos_des: np.ndarray | Sequence[Sequence[float]],
    foot_vel_des: np.ndarray | Sequence[Sequence[float]],
    planted_vel: np.ndarray | Sequence[Sequence[float]],
    leg_jac: np.ndarray,
    leg_bias: np.ndarray,
    joint_q: np.ndarray,
    joint_dq: np.ndarray,
    joint_damping: np.ndarray,
    gains: LegGains,
) -> LegCommand:
    """The motor command of all legs.

    stance: (4,) bool; forces: (4, 3) ground reaction forces (world); foot_pos, foot_vel, foot_pos_des,
    foot_vel_des: (4, 3) world; planted_vel: (4, 3) world, each foot's velocity relative to the trunk were it
    planted under the commanded motion (``planted_foot_velocity``; read for stance legs under
    ``DampingReference.COMMANDED`` only); leg_jac: (4, 3, 3); leg_bias: (4, 3); joint_q, joint_dq,
    joint_damping: (12,). Per leg, with f the leg's force (3,) and J its Jacobian (3, 3):

        tau = J^T f + tau_bias + D dq_ref,
        dq_des = J^-1 (v_des - v_base),   v_base = v - J dq   (swing legs; 0 for stance legs),
        dq_ref = dq (MEASURED);   J^-1 planted_vel (COMMANDED, stance legs);   dq_des (COMMANDED, swing legs),

    J^-1 r by the adjugate, J^-1 = adj(J) / det(J). Each leg is a few dozen multiplications, in plain
    floats: a numpy call on a (3,) or (3, 3) array costs about as much as twenty float operations.
    """
    kp_x, kp_y, kp_z = gains.swing_kp
    kd_x, kd_y, kd_z = gains.swing_kd
    down = _rows(stance)
    trotting = not all(down)
    commanded = gains.damping_at is DampingReference.COMMANDED
    f_all, p_all, v_all = _rows(forces), _rows(foot_pos), _rows(foot_vel)
    p_des_all, v_des_all, planted_all = _rows(foot_pos_des), _rows(foot_vel_des), _rows(planted_vel)
    jac_all, bias_all = _rows(leg_jac), _rows(leg_bias)
    dq, damping = _rows(joint_dq), _rows(joint_damping)
    tau: list[float] = []
    dq_des: list[float] = []
    kd: list[float] = []
    for leg in range(4):
        (a, b, c), (d, e, f), (g, h, k) = jac_all[leg]
        dq_0, dq_1, dq_2 = dq[3 * leg : 3 * leg + 3]
        ref_0, ref_1, ref_2 = dq_0, dq_1, dq_2
        swing = not down[leg]
        if not swing:
            f_x, f_y, f_z = f_all[leg]
            f_x, f_y, f_z = -f_x, -f_y, -f_z
            if commanded:
                ref_0, ref_1, ref_2 = _solve(a, b, c, d, e, f, g, h, k, *planted_all[leg])
        else:
            p_x, p_y, p_z = p_all[leg]
            pd_x, pd_y, pd_z = p_des_all[leg]
            v_x, v_y, v_z = v_all[leg]
            vd_x, vd_y, vd_z = v_des_all[leg]
            f_x = kp_x * (pd_x - p_x) + kd_x * (vd_x - v_x)
            f_y = kp_y * (pd_y - p_y) + kd_y * (vd_y - v_y)
            f_z = kp_z * (pd_z - p_z) + kd_z * (vd_z - v_z)
        if swing and trotting:
            # r = v_des - v_base = v_des - v + J dq; J^-1 r inline (the hot path: a call costs as much)
            r_0 = vd_x - v_x + a * dq_0 + b * dq_1 + c * dq_2
            r_1 = vd_y - v_y + d * dq_0 + e * dq_1 + f * dq_2
            r_2 = vd_z - v_z + g * dq_0 + h * dq_1 + k * dq_2
            c_00, c_01, c_02 = e * k - f * h, f * g - d * k, d * h - e * g  # cofactors of J's first row
            inv_det = 1.0 / (a * c_00 + b * c_01 + c * c_02)
            dq_swing = (
                (c_00 * r_0 + (c * h - b * k) * r_1 + (b * f - c * e) * r_2) * inv_det,
                (c_01 * r_0 + (a * k - c * g) * r_1 + (c * d - a * f) * r_2) * inv_det,
                (c_02 * r_0 + (b * g - a * h) * r_1 + (a * e - b * d) * r_2) * inv_det,
            )
            if commanded:
                ref_0, ref_1, ref_2 = dq_swing
        d_0, d_1, d_2 = damping[3 * leg : 3 * leg + 3]
        bias_0, bias_1, bias_2 = bias_all[leg]
        tau += (
            a * f_x + d * f_y + g * f_z + bias_0 + d_0 * ref_0,
            b * f_x + e * f_y + h * f_z + bias_1 + d_1 * ref_1,
            c * f_x + f * f_y + k * f_z + bias_2 + d_2 * ref_2,
        )
        if swing and trotting:
            dq_des += dq_swing
            kd += (gains.swing_joint_kd,) * 3
        else:
            dq_des += (0.0, 0.0, 0.0)
            kd += (gains.stance_joint_kd,) * 3
    return LegCommand(q=np.array(joint_q, float), dq=np.array(dq_des), kp=np.zeros(12), kd=np.array(kd),
                      tau=np.array(tau))  # fmt: skip


def _solve(
    a: float, b: float, c: float, d: float, e: float, f: float, g: float, h: float, k: float,
    r_0: float, r_1: float, r_2: float,
) -> tuple[float, float, float]:
    """J^-1 r for J = ((a, b, c), (d, e, f), (g, h, k)), by the adjugate: adj(J) r / det(J)."""
    c_00, c_01, c_02 = e * k - f * h, f * g - d * k, d * h - e * g  # cofactors of J's first row
    inv_det = 1.0 / (a * c_00 + b * c_01 + c * c_02)
    return (
        (c_00 * r_0 + (c * h - b * k) * r_1 + (b * f - c * e) * r_2) * inv_det,
        (c_01 * r_0 + (a * k - c * g) * r_1 + (c * d - a * f) * r_2) * inv_det,
        (c_02 * r_0 + (b * g - a * h) * r_1 + (a * e - b * d) * r_2) * inv_det,
    )


def planted_foot_velocity(
    foot_pos: np.ndarray, base_position: np.ndarray, velocity_des: Sequence[float], yaw_rate_des: float
) -> list[tuple[float, float, float]]:
    """Each foot's velocity relative to the trunk were it planted while the trunk moves as commanded,
    u = -(v_des + omega_des x r) with r the foot's offset from the trunk (4 x 3 floats, world; m/s).

    foot_pos: (4, 3) world, m; base_position: (3,) world, m; velocity_des: the trunk's (x, y), m/s;
    yaw_rate_des: rad/s (omega_des = (0, 0, yaw_rate_des)).
    """
    v_x, v_y = float(velocity_des[0]), float(velocity_des[1])
    b_x, b_y = float(base_position[0]), float(base_position[1])
    w = float(yaw_rate_des)
    return [(-(v_x - w * (y - b_y)), -(v_y + w * (x - b_x)), 0.0) for x, y, _ in foot_pos.tolist()]
