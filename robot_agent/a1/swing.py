"""Swing feet: Raibert-style footholds and a smooth lift-off to touch-down trajectory."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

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
    base_xy: Sequence[float],
    yaw: float,
    nominal_xy: Sequence[float],
    velocity: Sequence[float],
    velocity_des: Sequence[float],
    yaw_rate_des: float,
    time_to_touchdown_s: float,
    stance_s: float,
    height_m: float,
    params: SwingParams,
) -> tuple[float, float]:
    """Where a swing foot lands, world frame (x, y) (Raibert heuristic with a capture-point term).

    p_f = p_hip(t_td) + v T_st / 2 + k (v - v_des) + (h / g)^0.5 / 2 (v x omega_des), with the hip's nominal
    foot position carried to touch-down by the desired velocity and yaw rate (the yaw it turns by during
    the next half stance included, so turning feet land where the body will be); the offset terms are
    clipped to +-max_offset_m per axis. base_xy: the trunk's x, y (a longer sequence's first two);
    nominal_xy: the foot under the hip, trunk yaw frame; velocity, velocity_des: (2,) world. One foot in
    plain floats (a dozen operations: cheaper than numpy calls on 2-vectors).
    """
    t_td = time_to_touchdown_s
    heading = yaw + yaw_rate_des * (t_td + 0.5 * stance_s)  # the yaw at touch-down and half a stance
    c, s = math.cos(heading), math.sin(heading)
    n_x, n_y = nominal_xy[0], nominal_xy[1]
    v_x, v_y = velocity[0], velocity[1]
    vd_x, vd_y = velocity_des[0], velocity_des[1]
    lean = 0.5 * math.sqrt(height_m / GRAVITY_MPS2) * yaw_rate_des  # the centrifugal term's factor
    k, limit = params.raibert_gain, params.max_offset_m
    off_x = 0.5 * stance_s * v_x + k * (v_x - vd_x) + lean * v_y
    off_y = 0.5 * stance_s * v_y + k * (v_y - vd_y) - lean * v_x
    return (
        c * n_x - s * n_y + base_xy[0] + vd_x * t_td + min(max(off_x, -limit), limit),
        s * n_x + c * n_y + base_xy[1] + vd_y * t_td + min(max(off_y, -limit), limit),
    )


def swing_point(
    lift_off: Sequence[float],
    touch_down: Sequence[float],
    progress: float,
    swing_s: float,
    height_m: float,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Position and velocity (x, y, z) of a swing foot at ``progress`` in [0, 1] of a swing lasting swing_s.

    x, y, z blend from lift_off to touch_down (3,) with the smoothstep b(s) = 3 s^2 - 2 s^3; z adds the bump
    h 64 s^3 (1 - s)^3 (apex h at s = 1/2). Both start and end at rest; s is clipped to [0, 1]. Plain floats.
    """
    s = min(max(float(progress), 0.0), 1.0)
    u = 1.0 - s
    blend, d_blend = s * s * (3.0 - 2.0 * s), 6.0 * s * u / swing_s
    bump, d_bump = 64.0 * (s * u) ** 3, 192.0 * (s * u) ** 2 * (1.0 - 2.0 * s) / swing_s
    a_x, a_y, a_z = lift_off[0], lift_off[1], lift_off[2]
    step_x, step_y, step_z = touch_down[0] - a_x, touch_down[1] - a_y, touch_down[2] - a_z
    return (
        (a_x + blend * step_x, a_y + blend * step_y, a_z + blend * step_z + height_m * bump),
        (d_blend * step_x, d_blend * step_y, d_blend * step_z + height_m * d_bump),
    )
