"""Swing feet: Raibert-style footholds and a smooth lift-off to touch-down trajectory."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from protocol.errors import FieldError
from robot_agent.a1.mpc import GRAVITY_MPS2


@dataclass(frozen=True, slots=True)
class SwingParams:
    """Foothold and swing-height parameters."""

    height_m: float = 0.08
    """apex of the swing above the lift-off / touch-down line, m"""
    raibert_gain: float = 0.03
    """k in the foothold term k (v - v_des), s"""
    max_offset_m: float = 0.15
    """footholds stay within this distance (per axis) of the hip's nominal foot position, m"""

    def __post_init__(self) -> None:
        for name in ("height_m", "max_offset_m"):
            if not getattr(self, name) > 0:
                raise FieldError(name, f"must be > 0, got {getattr(self, name)}")
        if self.raibert_gain < 0:
            raise FieldError("raibert_gain", f"must be >= 0, got {self.raibert_gain}")


def foothold(
    base_position: np.ndarray,
    yaw: float,
    nominal_foot_body: np.ndarray,
    velocity: np.ndarray,
    velocity_des: np.ndarray,
    yaw_rate_des: float,
    time_to_touchdown_s: float | np.ndarray,
    stance_s: float,
    height_m: float,
    params: SwingParams,
) -> np.ndarray:
    """Where swing feet land, world frame x, y (Raibert heuristic with a capture-point term).

    p_f = p_hip(t_td) + v T_st / 2 + k (v - v_des) + (h / g)^0.5 / 2 (v x omega_des), with the hip's nominal
    foot position carried to touch-down by the desired velocity and yaw rate (the yaw it turns by during
    the next half stance included, so turning feet land where the body will be).
    nominal_foot_body: (3,) the foot under the hip, trunk yaw frame, or (k, 3) for k feet at once with
    time_to_touchdown_s (k,); velocity, velocity_des: (2,) world. Returns (2,), or (k, 2).
    """
    t_td = np.asarray(time_to_touchdown_s, float)
    heading = yaw + yaw_rate_des * (t_td + 0.5 * stance_s)  # (k,): the yaw at touch-down and half a stance
    c, s = np.cos(heading), np.sin(heading)
    nominal = np.asarray(nominal_foot_body, float)
    nx, ny = nominal[..., 0], nominal[..., 1]
    hip = np.stack((c * nx - s * ny, s * nx + c * ny), axis=-1)  # R_z(heading) nominal, x and y
    hip += base_position[:2] + velocity_des * t_td[..., None]
    v_x, v_y = float(velocity[0]), float(velocity[1])
    centrifugal = math.sqrt(height_m / GRAVITY_MPS2) * np.array([v_y * yaw_rate_des, -v_x * yaw_rate_des])
    centrifugal *= 0.5
    offset = 0.5 * stance_s * velocity + params.raibert_gain * (velocity - velocity_des) + centrifugal  # (2,)
    return hip + np.clip(offset, -params.max_offset_m, params.max_offset_m)


def swing_point(
    lift_off: np.ndarray,
    touch_down: np.ndarray,
    progress: float | np.ndarray,
    swing_s: float,
    height_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity of swing feet at ``progress`` in [0, 1] of a swing lasting swing_s.

    x, y, z blend from lift_off to touch_down with the smoothstep b(s) = 3 s^2 - 2 s^3; z adds the bump
    h 64 s^3 (1 - s)^3 (apex h at s = 1/2). Both start and end at rest. lift_off, touch_down: (3,) with a
    scalar progress, or (k, 3) with progress (k,); returns two arrays of their shape.
    """
    s = np.clip(np.asarray(progress, float), 0.0, 1.0)[..., None]
    blend, d_blend = 3 * s**2 - 2 * s**3, 6 * s * (1 - s)
    bump, d_bump = 64 * s**3 * (1 - s) ** 3, 192 * s**2 * (1 - s) ** 2 * (1 - 2 * s)
    step = touch_down - lift_off
    pos = lift_off + blend * step
    vel = d_blend * step / swing_s
    pos[..., 2:] += height_m * bump
    vel[..., 2:] += height_m * d_bump / swing_s
    return pos, vel
