"""The A1 agent's per-tick kernels written as numpy array operations: references for the plain-float ones.

The agent computes these in plain floats (a numpy call on a 3- or 4-vector costs about a microsecond, some
twenty float operations); these array forms state the same equations the way the papers write them, and the
tests check that both agree to rounding on random inputs.
"""

from __future__ import annotations

import math

import numpy as np

from protocol.geometry import face, rotation
from robot_agent.a1.leg_control import DampingReference, LegGains
from robot_agent.a1.mpc import GRAVITY_MPS2
from robot_agent.a1.swing import SwingParams


def leg_command(
    stance: np.ndarray,
    forces: np.ndarray,
    foot_pos: np.ndarray,
    foot_vel: np.ndarray,
    foot_pos_des: np.ndarray,
    foot_vel_des: np.ndarray,
    planted_vel: np.ndarray,
    leg_jac: np.ndarray,
    leg_bias: np.ndarray,
    joint_dq: np.ndarray,
    joint_damping: np.ndarray,
    gains: LegGains,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """tau, dq_des, kd (12,) each: tau = J^T f + tau_bias + D dq_ref, dq_des = J^-1 (v_des - (v - J dq)) on
    swing legs; dq_ref = dq (MEASURED), or J^-1 planted_vel on stance legs and dq_des on swing legs
    (COMMANDED)."""
    stance_3 = stance[:, None]
    f_swing = np.multiply(gains.swing_kp, foot_pos_des - foot_pos)
    f_swing += np.multiply(gains.swing_kd, foot_vel_des - foot_vel)
    f_leg = np.where(stance_3, -forces, f_swing)
    v_base = foot_vel - np.einsum("lij,lj->li", leg_jac, joint_dq.reshape(4, 3))
    trotting = not stance.all()
    swing_dq = np.linalg.solve(leg_jac, (foot_vel_des - v_base)[..., None])[..., 0]  # (4, 3)
    if gains.damping_at is DampingReference.MEASURED:
        ref = joint_dq.reshape(4, 3)
    else:
        planted_dq = np.linalg.solve(leg_jac, planted_vel[..., None])[..., 0]
        ref = np.where(stance_3, planted_dq, swing_dq)
    tau = np.einsum("lji,lj->li", leg_jac, f_leg) + leg_bias + joint_damping.reshape(4, 3) * ref
    if not trotting:
        return tau.reshape(12), np.zeros(12), np.full(12, gains.stance_joint_kd)
    dq_des = np.where(stance_3, 0.0, swing_dq).reshape(12)
    kd = np.where(stance_3, gains.stance_joint_kd, gains.swing_joint_kd).repeat(3)
    return tau.reshape(12), dq_des, kd


def foothold(
    base_position: np.ndarray,
    yaw: float,
    nominal_foot_body: np.ndarray,
    velocity: np.ndarray,
    velocity_des: np.ndarray,
    yaw_rate_des: float,
    time_to_touchdown_s: np.ndarray,
    stance_s: float,
    height_m: float,
    params: SwingParams,
) -> np.ndarray:
    """(k, 2) footholds of k feet: nominal_foot_body (k, 3), time_to_touchdown_s (k,)."""
    t_td = np.asarray(time_to_touchdown_s, float)
    heading = yaw + yaw_rate_des * (t_td + 0.5 * stance_s)
    c, s = np.cos(heading), np.sin(heading)
    nx, ny = nominal_foot_body[..., 0], nominal_foot_body[..., 1]
    hip = np.stack((c * nx - s * ny, s * nx + c * ny), axis=-1)
    hip += base_position[:2] + velocity_des * t_td[..., None]
    lean = 0.5 * math.sqrt(height_m / GRAVITY_MPS2) * yaw_rate_des
    centrifugal = lean * np.array([velocity[1], -velocity[0]])
    offset = 0.5 * stance_s * velocity + params.raibert_gain * (velocity - velocity_des) + centrifugal
    return hip + np.clip(offset, -params.max_offset_m, params.max_offset_m)


def swing_point(
    lift_off: np.ndarray, touch_down: np.ndarray, progress: np.ndarray, swing_s: float, height_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """(k, 3) positions and velocities of k swing feet at progress (k,)."""
    s = np.clip(np.asarray(progress, float), 0.0, 1.0)[..., None]
    blend, d_blend = 3 * s**2 - 2 * s**3, 6 * s * (1 - s)
    bump, d_bump = 64 * s**3 * (1 - s) ** 3, 192 * s**2 * (1 - s) ** 2 * (1 - 2 * s)
    step = touch_down - lift_off
    pos, vel = lift_off + blend * step, d_blend * step / swing_s
    pos[..., 2:] += height_m * bump
    vel[..., 2:] += height_m * d_bump / swing_s
    return pos, vel


def contact_target(
    footprint: tuple[float, ...],
    face_name: str,
    direction_body: np.ndarray,
    contact_point_body: np.ndarray,
    object_pose: np.ndarray,
    object_vel: np.ndarray,
    reach_m: float,
    standoff_m: float,
) -> dict[str, np.ndarray]:
    """normal, tangent, contact_point, contact_velocity, touching, pre (2,) each, world."""
    rot = rotation(float(object_pose[2]))
    normal = rot @ direction_body
    point = object_pose[:2] + rot @ contact_point_body
    rel = point - object_pose[:2]
    touching = point - reach_m * normal
    return {
        "normal": normal,
        "tangent": rot @ face(footprint, face_name).tangent,
        "contact_point": point,
        "contact_velocity": object_vel[:2] + object_vel[2] * np.array([-rel[1], rel[0]]),
        "touching": touching,
        "pre": touching - standoff_m * normal,
    }


def expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring a Taylor series of up to 16 terms."""
    norm = float(np.abs(m).sum(axis=0).max())
    squarings = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0.5 else 0
    scaled = m / 2.0**squarings
    result, term = np.eye(len(m)) + scaled, scaled
    for k in range(2, 17):
        term = term @ scaled / k
        result += term
    for _ in range(squarings):
        result = result @ result
    return result


def discretise(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order hold of any (A, B): A_d, B_d from expm([[A, B], [0, 0]] dt)."""
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = a, b
    e = expm(block * dt_s)
    return e[:n, :n], e[:n, n:]
