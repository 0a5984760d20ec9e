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
    stance_3 = stance[:, None]  # (4, 1)
    f_swing = np.multiply(gains.swing_kp, foot_pos_des - foot_pos)
    f_swing += np.multiply(gains.swing_kd, foot_vel_des - foot_vel)  # (4, 3)
    f_leg = np.where(stance_3, -forces, f_swing)  # (4, 3)
    tau = np.einsum("lji,lj->li", leg_jac, f_leg)  # J^T f per leg
    tau += leg_bias
    tau += (joint_damping * joint_dq).reshape(4, 3)
    if stance.all():
        dq_des = np.zeros(12)
        kd = np.full(12, gains.stance_joint_kd)
    else:
        # the joint velocity that moves the foot at v_des given the body's own motion: v = J dq + v_base
        dq_leg = joint_dq.reshape(4, 3)
        v_base = foot_vel - np.einsum("lij,lj->li", leg_jac, dq_leg)
        dq_des = np.linalg.solve(leg_jac, (foot_vel_des - v_base)[..., None])  # (4, 3, 1)
        dq_des = np.where(stance_3, 0.0, dq_des[..., 0]).reshape(12)
        kd = np.where(stance_3, gains.stance_joint_kd, gains.swing_joint_kd).repeat(3)
    return LegCommand(q=np.array(joint_q, float), dq=dq_des, kp=np.zeros(12), kd=kd, tau=tau.reshape(12))
