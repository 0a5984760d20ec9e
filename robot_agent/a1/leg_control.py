"""Leg control at the control rate: stance legs apply the MPC's forces, swing legs track their trajectory.

Stance:  tau = J^T (-f) + tau_bias + D dq           (the foot pushes on the ground against the reaction f)
Swing:   tau = J^T (Kp (p_des - p) + Kd (v_des - v)) + tau_bias + D dq
With J the foot Jacobian in world axes (3, 3) per leg, tau_bias the leg's gravity and Coriolis torques and D
the joints' passive damping (2 N m s/rad on an A1's hip and knee: uncompensated, it drags the stance legs and
pitches the trunk nose-down by about 0.1 rad at 0.3 m/s). The motor's own PD (at its faster rate) adds joint
damping toward the joint velocity that realises v_des.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from protocol.errors import FieldError


@dataclass(frozen=True, slots=True)
class LegGains:
    """Cartesian swing gains (N/m, N s/m, world axes x, y, z) and the motors' joint damping (N m s/rad)."""

    swing_kp: tuple[float, float, float] = (600.0, 600.0, 600.0)
    swing_kd: tuple[float, float, float] = (10.0, 10.0, 10.0)
    swing_joint_kd: float = 0.5
    stance_joint_kd: float = 0.0
    fallen_joint_kd: float = 1.0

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


def leg_command(
    stance: np.ndarray,
    forces: np.ndarray,
    foot_pos: np.ndarray,
    foot_vel: np.ndarray,
    foot_pos_des: np.ndarray,
    foot_vel_des: np.ndarray,
    leg_jac: np.ndarray,
    leg_bias: np.ndarray,
    joint_q: np.ndarray,
    joint_dq: np.ndarray,
    joint_damping: np.ndarray,
    gains: LegGains,
) -> LegCommand:
    """The motor command of all legs.

    stance: (4,) bool; forces: (4, 3) ground reaction forces (world); foot_pos, foot_vel, foot_pos_des,
    foot_vel_des: (4, 3) world; leg_jac: (4, 3, 3); leg_bias: (4, 3); joint_q, joint_dq, joint_damping: (12,).
    """
    kp_c, kd_c = np.asarray(gains.swing_kp), np.asarray(gains.swing_kd)
    f_swing = kp_c * (foot_pos_des - foot_pos) + kd_c * (foot_vel_des - foot_vel)  # (4, 3)
    f_leg = np.where(stance[:, None], -forces, f_swing)  # (4, 3)
    jt = leg_jac.transpose(0, 2, 1)  # (4, 3, 3)
    tau = np.einsum("lij,lj->li", jt, f_leg) + leg_bias + (joint_damping * joint_dq).reshape(4, 3)  # (4, 3)
    # the joint velocity that moves the foot at v_des given the body's own motion: v = J dq + v_base
    dq_leg = joint_dq.reshape(4, 3)
    v_base = foot_vel - np.einsum("lij,lj->li", leg_jac, dq_leg)
    dq_des = np.linalg.solve(leg_jac, (foot_vel_des - v_base)[..., None])[..., 0]  # (4, 3)
    dq_des = np.where(stance[:, None], 0.0, dq_des)
    kd = np.where(stance[:, None], gains.stance_joint_kd, gains.swing_joint_kd) * np.ones((4, 3))
    return LegCommand(
        q=np.asarray(joint_q, float).copy(),
        dq=dq_des.reshape(12),
        kp=np.zeros(12),
        kd=kd.reshape(12),
        tau=tau.reshape(12),
    )
