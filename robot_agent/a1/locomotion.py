"""Locomotion: the gait clock, the MPC (every ``mpc_every`` decisions), swing trajectories and leg control.

Each tick it takes the measured state and a planar base command (a desired pose and velocity, the gait and
the manipulation reaction) and returns the motor command.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from protocol.errors import FieldError
from robot_agent.a1.gait import STAND, TROT, Gait
from robot_agent.a1.kinematics import BodyState
from robot_agent.a1.leg_control import (
    DampingReference,
    LegCommand,
    LegGains,
    leg_command,
    planted_foot_velocity,
)
from robot_agent.a1.mpc import GRAVITY_MPS2, N_STATES, ConvexMpc, MpcParams, MpcSolution
from robot_agent.a1.swing import SwingParams, foothold, swing_point

_UNREAD = ((0.0, 0.0, 0.0),) * 4
"""the planted feet's velocities where the leg control does not read them"""


@dataclass(frozen=True, slots=True)
class LocomotionParams:
    """Timing and references of the locomotion controller."""

    mpc_every: int = 2
    """decisions between MPC solves: every other one of the A1's 250 Hz leg control, 125 Hz (the paper runs
    its MPC at 150 Hz, DRCL-USC's and Quadruped-PyMPC's convex MPCs run at 100 Hz)"""
    com_height_m: float = 0.25
    """the COM's reference height (the trunk stands at about 0.27 m)"""
    max_position_error_m: float = 0.08
    """the MPC's position reference stays this close to the robot (no wind-up when it cannot follow)"""
    max_yaw_error_rad: float = 0.4
    nominal_feet_body: tuple[tuple[float, float, float], ...] = (
        (0.183, -0.132, 0.0), (0.183, 0.132, 0.0), (-0.183, -0.132, 0.0), (-0.183, 0.132, 0.0),
    )  # fmt: skip
    """where each foot lands at rest, trunk yaw frame relative to the trunk (x, y; z unused), m"""
    mpc: MpcParams = field(default_factory=MpcParams)
    swing: SwingParams = field(default_factory=SwingParams)
    legs: LegGains = field(default_factory=LegGains)

    def __post_init__(self) -> None:
        if not 1 <= self.mpc_every <= 50:
            raise FieldError("mpc_every", f"must be in [1, 50], got {self.mpc_every}")
        for name in ("com_height_m", "max_position_error_m", "max_yaw_error_rad"):
            if not getattr(self, name) > 0:
                raise FieldError(name, f"must be > 0, got {getattr(self, name)}")
        if np.shape(self.nominal_feet_body) != (4, 3):
            raise FieldError("nominal_feet_body", f"must be 4 x 3 numbers, got {self.nominal_feet_body}")


class BaseCommand(NamedTuple):
    """What the behaviour asks of the body in one tick (world frame)."""

    position: np.ndarray
    """(2,) desired trunk x, y, m"""
    yaw: float
    """desired yaw, rad"""
    velocity: np.ndarray
    """(2,) desired velocity, m/s"""
    yaw_rate: float
    """desired yaw rate, rad/s"""
    gait: Gait
    reaction: np.ndarray
    """(2,) f_r^w / m: the manipulation reaction on the robot over its mass, m/s^2 (eq. 30)"""


def stand_command(position: np.ndarray, yaw: float) -> BaseCommand:
    """Stand still at (position, yaw)."""
    return BaseCommand(np.asarray(position, float)[:2], float(yaw), np.zeros(2), 0.0, STAND, np.zeros(2))


def walk_command(position: np.ndarray, yaw: float, velocity: np.ndarray, yaw_rate: float) -> BaseCommand:
    """Trot, tracking the moving reference (position, yaw) + (velocity, yaw_rate) t."""
    return BaseCommand(
        np.asarray(position, float)[:2],
        float(yaw),
        np.asarray(velocity, float),
        float(yaw_rate),
        TROT,
        np.zeros(2),
    )


class Locomotion:
    """Per-robot locomotion state: gait clock, swing lift-off points, the last MPC forces."""

    def __init__(
        self, mass_kg: float, joint_damping: np.ndarray, params: LocomotionParams = LocomotionParams()
    ) -> None:
        """mass_kg: the whole robot's; joint_damping: (12,) the joints' passive damping, N m s/rad."""
        self.params = params
        self.mass_kg = mass_kg
        self.joint_damping = np.asarray(joint_damping, float)
        self.mpc = ConvexMpc(params.mpc)
        self.gait: Gait = STAND
        self._t_s = 0.0
        self._tick = 0
        self._stance = [True] * 4
        self._lift_off = np.zeros((4, 3))
        self._forces = np.zeros((4, 3))
        self.applied_forces = np.zeros((4, 3))
        """(4, 3) the ground reaction forces the stance legs were last told to apply (0 in swing), world, N"""
        self.stance_age_s, self.stance_left_s = (0.0,) * 4, (0.0,) * 4
        """each leg's time since touchdown and to lift-off at the last tick (Gait.stance_times), s"""
        self.last_solution: MpcSolution | None = None
        """the latest MPC solve (its forces, iterations, status and timing)"""
        self._horizon_t = params.mpc.dt_s * np.arange(1, params.mpc.horizon + 1)
        """(N,) the MPC's prediction times t_k = k dt, s"""
        self._nominal = [tuple(map(float, foot)) for foot in params.nominal_feet_body]
        """each foot's rest position, trunk yaw frame (x, y, z floats)"""

    def _switch_gait(self, wanted: Gait) -> None:
        if wanted is self.gait:
            return
        if wanted is STAND and not all(self._stance):
            return  # wait for a moment with every foot down
        self.gait = wanted
        self._t_s = 0.0

    def _reference(self, body: BodyState, cmd: BaseCommand) -> tuple[np.ndarray, np.ndarray]:
        """x0 (15,) and X_ref (N, 15) of the MPC: x_ref_k = (0, 0, yaw + e_yaw + omega t_k, c + e_p + v t_k,
        h, 0, 0, omega, v, 0, g, f_r/m) at t_k = k dt, k = 1..N, with the pose errors e clipped (floats)."""
        p = self.params
        x0 = np.concatenate((body.rpy, body.com, body.ang_vel, body.lin_vel, (-GRAVITY_MPS2,), cmd.reaction))
        (p_x, p_y), (c_x, c_y) = body.position.tolist()[:2], body.com.tolist()[:2]
        (want_x, want_y), (v_x, v_y) = cmd.position.tolist(), cmd.velocity.tolist()
        yaw, limit = float(body.rpy[2]), p.max_position_error_m
        err_x, err_y = min(max(want_x - p_x, -limit), limit), min(max(want_y - p_y, -limit), limit)
        turn = p.max_yaw_error_rad
        yaw_err = min(max(math.remainder(cmd.yaw - yaw, 2 * math.pi), -turn), turn)
        t = self._horizon_t  # (N,)
        x_ref = np.empty((p.mpc.horizon, N_STATES))
        x_ref[:] = x0  # g and f_r/m carry over
        x_ref[:, 0:2] = 0.0
        x_ref[:, 2] = yaw + yaw_err + cmd.yaw_rate * t
        x_ref[:, 3] = p_x + (c_x - p_x) + err_x + v_x * t
        x_ref[:, 4] = p_y + (c_y - p_y) + err_y + v_y * t
        x_ref[:, 5] = p.com_height_m
        x_ref[:, 6:9] = (0.0, 0.0, cmd.yaw_rate)
        x_ref[:, 9:11] = (v_x, v_y)
        x_ref[:, 11] = 0.0
        return x0, x_ref

    def _swing_targets(
        self, body: BodyState, cmd: BaseCommand, stance: list[bool], progress: Sequence[float]
    ) -> tuple[list, list]:
        """Every foot's desired position and velocity (4 x 3 nested floats, world): a swing foot's point on
        its lift-off to foothold trajectory (``swing``), a stance foot where it is, at rest."""
        foot_pos = body.foot_pos.tolist()
        vel_des = [(0.0, 0.0, 0.0)] * 4
        if all(stance):
            return foot_pos, vel_des
        p, gait = self.params, self.gait
        swing_s, stance_s = gait.swing_s, gait.stance_s
        base, yaw = body.position.tolist(), float(body.rpy[2])
        velocity, velocity_des = body.lin_vel.tolist(), np.asarray(cmd.velocity, float).tolist()
        lift_off = self._lift_off.tolist()
        for leg, (down, s) in enumerate(zip(stance, progress, strict=True)):
            if down:
                continue
            x, y = foothold(base, yaw, self._nominal[leg], velocity, velocity_des, cmd.yaw_rate,
                            (1.0 - s) * swing_s, stance_s, p.com_height_m, p.swing)  # fmt: skip
            start = lift_off[leg]
            foot_pos[leg], vel_des[leg] = swing_point(start, (x, y, start[2]), s, swing_s, p.swing.height_m)
        return foot_pos, vel_des

    def update(
        self, body: BodyState, joint_q: np.ndarray, joint_dq: np.ndarray, cmd: BaseCommand, dt_s: float
    ) -> LegCommand:
        """One control tick: the motor command for the measured ``body`` under ``cmd``."""
        p = self.params
        self._switch_gait(cmd.gait)
        gait = self.gait
        stance, self.stance_age_s, self.stance_left_s, progress = gait.state(self._t_s)  # (4,) each
        legs_down = stance.tolist()
        for leg, (was_down, down) in enumerate(zip(self._stance, legs_down, strict=True)):
            if was_down and not down:  # lifted this tick
                self._lift_off[leg] = body.foot_pos[leg]
        self._stance = legs_down
        if self._tick % p.mpc_every == 0:
            x0, x_ref = self._reference(body, cmd)
            contact = gait.horizon(self._t_s, p.mpc.dt_s, p.mpc.horizon)
            contact[0] = stance
            self.last_solution = self.mpc.solve(
                x0, x_ref, contact, body.foot_pos - body.com, body.inertia, self.mass_kg
            )
            self._forces = self.last_solution.forces[0]
        forces = np.where(stance[:, None], self._forces, 0.0)
        self.applied_forces = forces
        pos_des, vel_des = self._swing_targets(body, cmd, legs_down, progress)
        self._t_s += dt_s
        self._tick += 1
        planted = (planted_foot_velocity(body.foot_pos, body.position, cmd.velocity, cmd.yaw_rate)
                   if p.legs.damping_at is DampingReference.COMMANDED else _UNREAD)  # fmt: skip
        return leg_command(
            legs_down, forces, body.foot_pos, body.foot_vel, pos_des, vel_des, planted, body.leg_jac,
            body.leg_bias, joint_q, joint_dq, self.joint_damping, p.legs,
        )  # fmt: skip
