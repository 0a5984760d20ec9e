"""The pusher's behaviour: approach its contact point, engage until the plate feels the object, push.

A small state machine over numpy arrays, no Zenoh or MuJoCo. Each control tick it maps what the robot measures
(its planar pose and velocity, its plate force), the object's measured state at p and its allocation to the
motor command (world-frame force on the x/y slides and torque on the yaw hinge).

Modes (the machine is ``robot_agent.modes``'s, shared with every kind):
- ``idle``: no allocation for this robot: hold where it is, with zero push force;
- ``approach``: drive to the pre-contact pose, ``standoff_m`` out from the contact point along the face
  normal, facing the face; around the object when it is on another side (``robot_agent.route``);
- ``engage``: close in along the normal at ``engage_speed_mps`` relative to the object until the plate
  touches (the debounced flag of ``robot_agent.contact``: the raw press, > 1 N against a 1.5 N preload,
  chattered);
- ``push``: press with the allocated force (at least ``preload_n`` to keep contact), follow the contact
  point as the allocation moves it along the face, turn with the object; fall back to ``engage`` when the
  debounced contact has been lost for ``lost_after_s``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from protocol.errors import FieldError
from protocol.messages import AgentMode, RobotAllocation
from protocol.obstacles import Obstacle
from robot_agent.contact import ContactDebounce, ContactState
from robot_agent.modes import FaceFollower, approach_aim, contact_target, detour_aim, next_mode
from robot_agent.pusher.description import DEFAULT_PARAMS, PusherParams
from robot_agent.route import obstacle_margin_m, ring_margin_m

PUSHER_CONTACT = ContactDebounce(on_n=1.0, off_n=0.5, off_after_s=0.05, filter_s=0.02)
"""the plate's debounced contact: on above 1 N filtered (0.02 s), off under 0.5 N for 0.05 s"""


@dataclass(frozen=True, slots=True)
class PusherGains:
    """Gains and thresholds of the pusher's behaviour (forces in N, distances in m)."""

    kp_pos: float = 250.0
    kd_pos: float = 110.0
    kp_yaw: float = 60.0
    kd_yaw: float = 12.0
    force_feedback: float = 0.5
    """gain on the plate-force error: the object gets the allocated force despite the robot's own inertia"""
    kd_follow: float = 30.0
    """damping of the robot's normal velocity relative to the face it pushes, N s/m"""
    standoff_m: float = 0.15
    arrive_tol_m: float = 0.03
    arrive_tol_rad: float = 0.08
    engage_speed_mps: float = 0.12
    contact: ContactDebounce = PUSHER_CONTACT
    preload_n: float = 1.5
    lost_after_s: float = 0.1
    reapproach_dist_m: float = 0.2
    push_share: float = 0.9
    """share of the drive's force limit offered for pushing; the rest is for tracking and its own inertia"""

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            if name != "contact" and not getattr(self, name) >= 0:
                raise FieldError(name, f"must be >= 0, got {getattr(self, name)}")


@dataclass(frozen=True, slots=True)
class PusherOutput:
    """What the controller decides in one tick."""

    mode: AgentMode
    tau: np.ndarray
    """(3,) feed-forward force x, force y (world, N) and yaw torque (N m)"""
    in_contact: bool
    contact_point: np.ndarray
    """(2,) world: the plate's front centre"""
    contact_normal: np.ndarray
    """(2,) world: the plate's pushing direction"""


def push_limit_n(params: PusherParams, gains: PusherGains) -> float:
    """The largest push force a pusher offers the coordinator, N: its drive's limit less a margin."""
    return gains.push_share * params.force_limit_n


class PusherController:
    """Per-robot behaviour state; ``update`` is called once per control tick."""

    def __init__(
        self,
        footprint_about_p: tuple[float, ...],
        params: PusherParams = DEFAULT_PARAMS,
        gains: PusherGains = PusherGains(),
        obstacles: Sequence[Obstacle] = (),
    ) -> None:
        self.footprint = footprint_about_p
        self.params = params
        self.gains = gains
        self.mode = AgentMode.IDLE
        self._hold: np.ndarray | None = None
        self._no_contact_s = 0.0
        self._lining_up = False
        self._faces = FaceFollower()
        self._ring_margin_m = ring_margin_m(2 * params.plate_reach_m, 2 * params.half_width_m)
        clear_m = obstacle_margin_m(2 * params.plate_reach_m, 2 * params.half_width_m)
        self._obstacles = tuple(o.polygon(clear_m) for o in obstacles)
        """the course's obstacles, grown by how far the robot's centre keeps from them (world polygons)"""
        self.contact = ContactState(gains.contact)

    @property
    def push_limit_n(self) -> float:
        """The largest push force it offers the coordinator, N: its drive's limit less a margin."""
        return push_limit_n(self.params, self.gains)

    def update(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        plate_force_w: np.ndarray,
        object_pose: np.ndarray,
        object_vel: np.ndarray,
        allocation: RobotAllocation | None,
        dt_s: float,
    ) -> PusherOutput:
        """One tick. q, dq: (3,) [x, y, yaw] of the robot and rates; plate_force_w: (3,) force on the plate;
        object_pose, object_vel: (3,) at p; dt_s: control period."""
        g, reach = self.gains, self.params.plate_reach_m
        heading = np.array([math.cos(q[2]), math.sin(q[2])])
        plate_point = q[:2] + reach * heading
        press_n = max(0.0, -float(plate_force_w[:2] @ heading))  # the object pushes back on the plate
        in_contact = self.contact.update(press_n, dt_s)
        if allocation is None:
            self.mode = AgentMode.IDLE
            if self._hold is None:
                self._hold = q.copy()
            tau = self._track(q, dq, self._hold, np.zeros(3))
            return PusherOutput(self.mode, tau, in_contact, plate_point, heading)
        self._hold = None
        target = contact_target(self.footprint, allocation, object_pose, object_vel, reach, g.standoff_m)
        n_w, t_w, c_vel = target.normal, target.tangent, target.contact_velocity
        offsets = target.offsets(q[:2], float(q[2]))
        yaw_err, lateral = offsets.yaw_err_rad, offsets.lateral_m
        moved, on_face = self._faces.update(allocation.face, in_contact)
        if moved:
            self.mode = AgentMode.APPROACH
        self._no_contact_s = 0.0 if on_face else self._no_contact_s + dt_s
        self.mode = next_mode(self.mode, offsets, on_face, self._no_contact_s, g)

        yaw_vel_des = object_vel[2]
        if self.mode == AgentMode.APPROACH:
            detour = detour_aim(
                target, offsets, self.footprint, object_pose, q[:2], self._ring_margin_m, self._obstacles
            )
            if detour is None:
                aim, self._lining_up = approach_aim(target, offsets, self._lining_up)
            else:
                aim = detour.aim
                yaw_err = 0.0 if detour.near else yaw_err
            tau = self._track(
                q, dq, np.array([aim[0], aim[1], q[2] + yaw_err]), np.array([*c_vel, yaw_vel_des])
            )
        else:
            # tangential and yaw tracking of the contact point; along the normal, velocity or force control
            v_rel = dq[:2] - c_vel
            f_t = g.kp_pos * (-lateral) - g.kd_pos * float(v_rel @ t_w)
            if self.mode == AgentMode.ENGAGE:
                f_n = g.kd_pos * (g.engage_speed_mps - float(v_rel @ n_w))
            else:
                target = max(allocation.force_n if allocation.active else 0.0, g.preload_n)
                # follow the face as it moves (the robot's own inertia), plus feedback on the pressing force
                f_n = target + g.force_feedback * (target - press_n) - g.kd_follow * float(v_rel @ n_w)
            torque = g.kp_yaw * yaw_err + g.kd_yaw * (yaw_vel_des - dq[2])
            tau = np.array([*(f_n * n_w + f_t * t_w), torque])
        return PusherOutput(self.mode, tau, in_contact, plate_point, heading)

    def _track(self, q: np.ndarray, dq: np.ndarray, q_des: np.ndarray, dq_des: np.ndarray) -> np.ndarray:
        """PD force toward a planar pose (3,), world frame."""
        g = self.gains
        err = q_des - q
        err[2] = math.remainder(err[2], 2 * math.pi)
        kp = np.array([g.kp_pos, g.kp_pos, g.kp_yaw])
        kd = np.array([g.kd_pos, g.kd_pos, g.kd_yaw])
        return kp * err + kd * (dq_des - dq)  # (3,)
