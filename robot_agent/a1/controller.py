"""The A1's loco-manipulation behaviour (paper section III-D): stand, approach, engage, push; detect a fall.

Modes:
- ``idle``: no allocation (or still settling after the spawn): stand still where it is;
- ``approach``: trot to the pre-contact pose, ``standoff_m`` out from its contact point along the face normal,
  facing the face;
- ``engage``: trot in along the normal at ``engage_speed_mps`` relative to the object until the push plate
  senses contact (``contact_force_n``);
- ``push``: the allocated force enters the MPC as the reaction f_r^w / m = -F n / m (eq. 30); along the face
  the desired position follows the contact point as the allocation moves it, along the normal the desired
  velocity is the contact point's plus an admittance term on the (filtered) plate-force error, so the plate
  presses with F on average despite the trot's bounce; the desired yaw follows the object's. Back to
  ``engage`` when contact is lost for ``lost_after_s``, and to ``approach`` when far from the contact point;
- ``fallen``: the trunk is below ``fall_height_m`` or tilted past ``fall_tilt_rad``; the motors go limp
  (damping only) and it stays there.

The robot spawns in its home pose (the joints' ``ref``), so standing up is the stand gait settling for
``settle_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from protocol.geometry import face, rotation
from protocol.messages import RobotAllocation
from robot_agent.a1.description import DEFAULT_PARAMS
from robot_agent.a1.gait import TROT
from robot_agent.a1.kinematics import BodyState, RobotModel
from robot_agent.a1.leg_control import LegCommand
from robot_agent.a1.locomotion import BaseCommand, Locomotion, LocomotionParams, stand_command
from robot_agent.a1.mpc import reaction_state


@dataclass(frozen=True, slots=True)
class A1Gains:
    """Thresholds and gains of the behaviour (distances m, speeds m/s, forces N, times s, angles rad)."""

    settle_s: float = 0.3
    standoff_m: float = 0.15
    arrive_tol_m: float = 0.06
    arrive_tol_rad: float = 0.12
    approach_gain: float = 1.2
    """1/s: approach velocity per metre of distance to the pre-contact pose"""
    max_speed_mps: float = 0.4
    yaw_gain: float = 1.5
    max_yaw_rate: float = 0.6
    engage_speed_mps: float = 0.2
    contact_force_n: float = 2.0
    preload_n: float = 4.0
    force_feedback: float = 1.0
    """gain on the plate-force error added to the MPC's reaction (legs and joint friction lose some force)"""
    force_integral_per_s: float = 3.0
    """integral gain on the plate-force error (while the plate touches the object), 1/s"""
    max_force_integral_n: float = 15.0
    max_push_speed_mps: float = 0.8
    """the fastest it follows an object, m/s (a trotting A1's safe speed)"""
    admittance_mps_per_n: float = 0.01
    """push: closing speed along the normal per newton of plate-force shortfall (m/s per N)"""
    max_admittance_mps: float = 0.15
    push_limit_n: float = 28.0
    """the push force it offers the coordinator: what its feet held with the MPC's friction cone (measured)"""
    force_filter_s: float = 0.05
    """time constant of the low-pass filter on the plate force, s"""
    lost_after_s: float = 0.3
    reapproach_dist_m: float = 0.25
    fall_height_m: float = 0.14
    fall_tilt_rad: float = 0.8

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")


class A1Output(NamedTuple):
    """What the controller decides in one tick."""

    mode: str
    command: LegCommand
    in_contact: bool
    contact_point: np.ndarray
    """(2,) world: the plate's front centre"""
    contact_normal: np.ndarray
    """(2,) world: the plate's pushing direction (the trunk's heading)"""
    fallen: bool
    force_limit_n: float
    """the largest push force it can give now, N"""


def _wrap(angle: float) -> float:
    return math.remainder(angle, 2 * math.pi)


class A1Controller:
    """Per-robot behaviour state; ``update`` is called once per control tick."""

    def __init__(
        self,
        footprint_about_p: tuple[float, ...],
        model: RobotModel | None = None,
        gains: A1Gains = A1Gains(),
        locomotion: LocomotionParams | None = None,
        plate_reach_m: float = DEFAULT_PARAMS.plate_reach_m,
    ) -> None:
        self.footprint = footprint_about_p
        self.model = model if model is not None else RobotModel()
        self.gains = gains
        self.locomotion = Locomotion(
            self.model.mass_kg, self.model.model.dof_damping[6:], locomotion or LocomotionParams()
        )
        self.plate_reach_m = plate_reach_m
        self.mode = "idle"
        self.fallen = False
        self._t_s = 0.0
        self._hold: tuple[np.ndarray, float] | None = None
        self._no_contact_s = 0.0
        self._press_n = 0.0
        self._force_integral_n = 0.0

    def update(
        self,
        base_position: np.ndarray,
        base_quat: np.ndarray,
        base_lin_vel: np.ndarray,
        base_ang_vel: np.ndarray,
        joint_q: np.ndarray,
        joint_dq: np.ndarray,
        plate_force_w: np.ndarray,
        object_pose: np.ndarray,
        object_vel: np.ndarray,
        allocation: RobotAllocation | None,
        dt_s: float,
    ) -> A1Output:
        """One tick from the measured state (RobotState's fields), the object's state at p (3,), (3,) and the
        allocation; plate_force_w (3,) is the contact force on the plate, world frame."""
        g = self.gains
        body = self.model.update(base_position, base_quat, base_lin_vel, base_ang_vel, joint_q, joint_dq)
        yaw = float(body.rpy[2])
        heading = np.array([math.cos(yaw), math.sin(yaw)])
        plate_point = body.position[:2] + self.plate_reach_m * heading
        press_n = max(0.0, -float(np.asarray(plate_force_w)[:2] @ heading))  # the object pushes back
        in_contact = press_n > g.contact_force_n
        self._press_n += min(1.0, dt_s / max(g.force_filter_s, dt_s)) * (press_n - self._press_n)
        self._t_s += dt_s
        tilt = math.acos(float(np.clip(body.rotation[2, 2], -1.0, 1.0)))
        if self.fallen or body.position[2] < g.fall_height_m or tilt > g.fall_tilt_rad:
            self.fallen, self.mode = True, "fallen"
            limp = self.locomotion.params.legs.fallen_joint_kd
            z = np.zeros(12)
            command = LegCommand(np.asarray(joint_q, float), z, z, np.full(12, limp), z)
            return A1Output(self.mode, command, in_contact, plate_point, heading, True, 0.0)
        if allocation is None or self._t_s < g.settle_s:
            self.mode = "idle"
            if self._hold is None:
                self._hold = (body.position[:2].copy(), yaw)
            cmd = stand_command(*self._hold)
        else:
            self._hold = None
            cmd = self._manipulate(body, heading, in_contact, object_pose, object_vel, allocation, dt_s)
        command = self.locomotion.update(body, joint_q, joint_dq, cmd, dt_s)
        return A1Output(self.mode, command, in_contact, plate_point, heading, False, g.push_limit_n)

    def _manipulate(
        self,
        body: BodyState,
        heading: np.ndarray,
        in_contact: bool,
        object_pose: np.ndarray,
        object_vel: np.ndarray,
        allocation: RobotAllocation,
        dt_s: float,
    ) -> BaseCommand:
        """The mode machine of approach, engage and push, and its base command."""
        g = self.gains
        p, yaw = body.position[:2], float(body.rpy[2])
        rot = rotation(float(object_pose[2]))
        n_w = rot @ np.asarray(allocation.direction_body)  # (2,)
        t_w = rot @ face(self.footprint, allocation.face).tangent
        c_w = np.asarray(object_pose[:2]) + rot @ np.asarray(allocation.contact_point_body)  # (2,)
        rel = c_w - np.asarray(object_pose[:2])
        c_vel = np.asarray(object_vel[:2]) + object_vel[2] * np.array([-rel[1], rel[0]])
        yaw_des = math.atan2(n_w[1], n_w[0])
        yaw_err = _wrap(yaw_des - yaw)
        touching = c_w - self.plate_reach_m * n_w  # trunk position with the plate on the contact point
        pre = touching - g.standoff_m * n_w
        self._no_contact_s = 0.0 if in_contact else self._no_contact_s + dt_s
        along = float((p - touching) @ n_w)  # < 0 when short of the face
        lateral = float((p - touching) @ t_w)

        if self.mode in ("idle", "approach"):
            far = np.linalg.norm(p - pre) > g.arrive_tol_m or abs(yaw_err) > g.arrive_tol_rad
            self.mode = "approach" if far and not in_contact else "engage"
        if self.mode == "engage" and in_contact:
            self.mode = "push"
        if self.mode == "push" and self._no_contact_s > g.lost_after_s:
            self.mode = "engage"
        if self.mode == "engage" and (
            abs(lateral) > g.reapproach_dist_m or along < -2 * g.standoff_m or abs(yaw_err) > 0.5
        ):
            self.mode = "approach"

        if self.mode != "push":
            self._force_integral_n = 0.0
        yaw_rate = float(np.clip(g.yaw_gain * yaw_err, -g.max_yaw_rate, g.max_yaw_rate)) + float(
            object_vel[2]
        )
        reaction = np.zeros(2)
        if self.mode == "approach":
            step = pre - p
            speed = min(g.max_speed_mps, g.approach_gain * float(np.linalg.norm(step)))
            velocity = c_vel + speed * step / max(float(np.linalg.norm(step)), 1e-9)
            position = pre
        elif self.mode == "engage":
            velocity = c_vel + g.engage_speed_mps * n_w
            position = p - lateral * t_w
        else:
            force_n = max(allocation.force_n if allocation.active else 0.0, g.preload_n)
            error_n = force_n - self._press_n
            if in_contact:  # no wind-up while the object is out of reach
                self._force_integral_n = float(np.clip(
                    self._force_integral_n + g.force_integral_per_s * error_n * dt_s,
                    -g.max_force_integral_n, g.max_force_integral_n,
                ))  # fmt: skip
            reaction_n = max(0.0, force_n + g.force_feedback * error_n + self._force_integral_n)
            reaction = reaction_state(reaction_n * n_w, self.model.mass_kg)
            shortfall = g.admittance_mps_per_n * (force_n - self._press_n)
            velocity = c_vel + float(np.clip(shortfall, -g.max_admittance_mps, g.max_admittance_mps)) * n_w
            speed = float(np.linalg.norm(velocity))
            if speed > g.max_push_speed_mps:
                velocity = velocity * (g.max_push_speed_mps / speed)
            position = p - lateral * t_w
        return BaseCommand(position, yaw_des, velocity, yaw_rate, TROT, reaction)
