"""The A1's loco-manipulation behaviour (paper section III-D): stand, approach, engage, push; detect a fall.

Modes:
- ``idle``: no allocation (or still settling after the spawn): stand still where it is;
- ``approach``: trot to the pre-contact pose, ``standoff_m`` out from its contact point along the face normal,
  facing the face; around the object when it is on another side (``robot_agent.route``);
- ``engage``: trot in along the normal at ``engage_speed_mps`` relative to the object until the push plate
  senses contact (the debounced flag of ``robot_agent.contact`` on the filtered plate force);
- ``push``: the allocated force enters the MPC as the reaction f_r^w / m = -F n / m (eq. 30); along the face
  the desired position follows the contact point as the allocation moves it, along the normal the desired
  velocity is the contact point's plus an admittance term on the (filtered) plate-force error, so the plate
  presses with F on average despite the trot's bounce; the desired yaw follows the object's. Back to
  ``engage`` when the debounced contact is lost for ``lost_after_s``, and to ``approach`` when far from the
  contact point;
- ``fallen``: the trunk is below ``fall_height_m`` or tilted past ``fall_tilt_rad``; the motors go limp
  (damping only) and it stays there.

The robot spawns in its home pose (the joints' ``ref``), so standing up is the stand gait settling for
``settle_s``.

Force limit: the robot reports F_lim = push_share mu_b m g, with mu_b its belief of the ground's friction
(``friction.py``, learnt from its own feet) and m g its weight: the MPC keeps each foot force in mu_b's cone
(given to it each tick), and the trot's balance needs the rest of the feet's friction mu_b m g (measured
pushing a fixed box). Fallen, it reports 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from protocol.errors import FieldError
from protocol.messages import AgentMode, RobotAllocation
from protocol.obstacles import Obstacle
from robot_agent.a1.description import A1_WIDTH_M, DEFAULT_PARAMS
from robot_agent.a1.friction import DEFAULT_FRICTION, FrictionBelief, FrictionParams
from robot_agent.a1.gait import TROT
from robot_agent.a1.kinematics import BodyState, RobotModel
from robot_agent.a1.leg_control import LegCommand
from robot_agent.a1.locomotion import BaseCommand, Locomotion, LocomotionParams, stand_command
from robot_agent.a1.mpc import GRAVITY_MPS2, reaction_state
from robot_agent.contact import ContactDebounce, ContactState
from robot_agent.modes import FaceFollower, contact_target, detour_aim, next_mode
from robot_agent.route import obstacle_margin_m, ring_margin_m

A1_CONTACT = ContactDebounce(on_n=0.6, off_n=0.3, off_after_s=0.1, filter_s=0.05)
"""the plate's debounced contact: on above 0.6 N filtered (0.05 s), off under 0.3 N for 0.1 s"""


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
    contact: ContactDebounce = A1_CONTACT
    preload_n: float = 1.0
    """the least it presses while pushing, to keep contact: an unasked push the coordinator cannot cancel
    (a robot on the side of adaptive_drop, allocated nothing, turned the object's path: it ended 0.40 m off
    at 4 N; at 2 N 0.07 m, and 0.107 m on a variant; at 1 N, 0.064 m on that variant). The regain speed
    keeps so light a touch in contact"""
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
    regain_speed_mps: float = 0.08
    """push: the least closing speed while the plate has come off the object (filtered press under the
    contact's off_n): at 0.01 m/s per N, a 2 N preload alone closed a gap of millimetres at 0.02 m/s, slower
    than the loss timer (a contact loss in qp_vs_heuristic)"""
    push_share: float = 0.6
    """F_lim = push_share mu_b m g: the share of the feet's friction the push gets (measured, see above)"""
    lost_after_s: float = 0.2
    """push falls back to engage when the debounced contact has been off this long (after its own 0.1 s)"""
    reapproach_dist_m: float = 0.25
    fall_height_m: float = 0.14
    fall_tilt_rad: float = 0.8

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            if name != "contact" and not getattr(self, name) >= 0:
                raise FieldError(name, f"must be >= 0, got {getattr(self, name)}")


class A1Output(NamedTuple):
    """What the controller decides in one tick."""

    mode: AgentMode
    command: LegCommand
    in_contact: bool
    contact_point: np.ndarray
    """(2,) world: the plate's front centre"""
    contact_normal: np.ndarray
    """(2,) world: the plate's pushing direction (the trunk's heading)"""
    fallen: bool
    force_limit_n: float
    """the largest push force it can give now, N"""


def push_reaction_n(
    force_n: float, press_n: float, integral_n: float, in_contact: bool, gains: A1Gains, dt_s: float
) -> tuple[float, float]:
    """The push force the MPC balances (its reaction state is -F_r n / m, eq. 30) and the new integral, N.

        e = F - p_f,   I <- clip(I + k_i e dt, +-I_max) while in contact,   F_r = max(0, F + k_f e + I)

    F the allocated force, p_f the filtered plate force: the legs, their joints' friction and the trot's
    bounce lose some of the force the MPC asks, which the feedback k_f e and the integral I make up.
    """
    error_n = force_n - press_n
    if in_contact:  # no wind-up while the object is out of reach
        integral_n = integral_n + gains.force_integral_per_s * error_n * dt_s
        integral_n = float(min(max(integral_n, -gains.max_force_integral_n), gains.max_force_integral_n))
    return max(0.0, force_n + gains.force_feedback * error_n + integral_n), integral_n


def force_limit_n(gains: A1Gains, mu: float, mass_kg: float) -> float:
    """F_lim = push_share mu m g, N: what an A1 of ``mass_kg`` that believes the ground's friction is ``mu``
    offers the coordinator."""
    return gains.push_share * mu * mass_kg * GRAVITY_MPS2


class A1Controller:
    """Per-robot behaviour state; ``update`` is called once per control tick."""

    def __init__(
        self,
        footprint_about_p: tuple[float, ...],
        model: RobotModel | None = None,
        gains: A1Gains = A1Gains(),
        locomotion: LocomotionParams | None = None,
        plate_reach_m: float = DEFAULT_PARAMS.plate_reach_m,
        friction: FrictionParams = DEFAULT_FRICTION,
        obstacles: Sequence[Obstacle] = (),
    ) -> None:
        self.footprint = footprint_about_p
        self.model = model if model is not None else RobotModel()
        self.gains = gains
        self.locomotion = Locomotion(
            self.model.mass_kg, self.model.model.dof_damping[6:], locomotion or LocomotionParams()
        )
        self.plate_reach_m = plate_reach_m
        self.mode = AgentMode.IDLE
        self.fallen = False
        self._t_s = 0.0
        self._hold: tuple[np.ndarray, float] | None = None
        self._no_contact_s = 0.0
        self._faces = FaceFollower()
        self._ring_margin_m = ring_margin_m(2 * plate_reach_m, A1_WIDTH_M)
        clear_m = obstacle_margin_m(2 * plate_reach_m, A1_WIDTH_M)
        self._obstacles = tuple(o.polygon(clear_m) for o in obstacles)
        """the course's obstacles, grown by how far the robot's centre keeps from them (world polygons)"""
        self.contact = ContactState(gains.contact)
        self.friction = FrictionBelief(friction)
        self._force_integral_n = 0.0
        self.last_base_command: BaseCommand | None = None
        """what the behaviour last asked of the locomotion (for inspection)"""

    @property
    def force_limit_n(self) -> float:
        """F_lim = push_share mu_b m g, N (0 once fallen)."""
        if self.fallen:
            return 0.0
        return force_limit_n(self.gains, self.friction.mu, self.model.mass_kg)

    def _learn_friction(self, body: BodyState, foot_force_n: Sequence[float] | None, dt_s: float) -> None:
        """Update mu_b from the feet the last command stood on, and hand it to the MPC (in 0.01 steps, so the
        QP's friction rows are rebuilt a few times while it changes, not every solve)."""
        loco = self.locomotion
        forces, velocities = loco.applied_forces.tolist(), body.foot_vel.tolist()  # (4, 3) each
        # r = ||f_xy|| / f_z and ||v_xy|| per foot, in plain floats (four feet)
        ratio = [math.hypot(f_x, f_y) / max(f_z, 1e-9) for f_x, f_y, f_z in forces]
        speed = [math.hypot(v_x, v_y) for v_x, v_y, _ in velocities]
        # without the feet's sensors, a foot carries what it was told to
        load = [f_z for _, _, f_z in forces] if foot_force_n is None else foot_force_n
        self.friction.update(loco.stance_age_s, loco.stance_left_s, load, speed, ratio, dt_s)
        loco.mpc.set_friction(math.floor(self.friction.mu * 100.0 + 1e-9) / 100.0)

    def update(
        self,
        base_position: Sequence[float],
        base_quat: Sequence[float],
        base_lin_vel: Sequence[float],
        base_ang_vel: Sequence[float],
        joint_q: Sequence[float],
        joint_dq: Sequence[float],
        plate_force_w: Sequence[float],
        object_pose: Sequence[float],
        object_vel: Sequence[float],
        allocation: RobotAllocation | None,
        dt_s: float,
        foot_force_n: Sequence[float] | None = None,
    ) -> A1Output:
        """One tick from the measured state (RobotState's fields, tuples or arrays), the object's state at p
        (3,), (3,) and the allocation; plate_force_w (3,) is the contact force on the plate, world frame;
        foot_force_n (4,) the feet's normal forces, N (RobotState.foot_force)."""
        g = self.gains
        body = self.model.update(base_position, base_quat, base_lin_vel, base_ang_vel, joint_q, joint_dq)
        yaw = float(body.rpy[2])
        cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
        heading = np.array((cos_yaw, sin_yaw))
        x, y = body.position.tolist()[:2]
        plate_point = np.array((x + self.plate_reach_m * cos_yaw, y + self.plate_reach_m * sin_yaw))
        f_x, f_y = float(plate_force_w[0]), float(plate_force_w[1])
        press_n = max(0.0, -(f_x * cos_yaw + f_y * sin_yaw))  # the object pushes back
        in_contact = self.contact.update(press_n, dt_s)
        self._t_s += dt_s
        tilt = math.acos(min(max(float(body.rotation[2, 2]), -1.0), 1.0))
        if self.fallen or body.position[2] < g.fall_height_m or tilt > g.fall_tilt_rad:
            self.fallen, self.mode = True, AgentMode.FALLEN
            limp = self.locomotion.params.legs.fallen_joint_kd
            z = np.zeros(12)
            command = LegCommand(np.asarray(joint_q, float), z, z, np.full(12, limp), z)
            return A1Output(self.mode, command, in_contact, plate_point, heading, True, 0.0)
        self._learn_friction(body, foot_force_n, dt_s)
        if allocation is None or self._t_s < g.settle_s:
            self.mode = AgentMode.IDLE
            if self._hold is None:
                self._hold = (body.position[:2].copy(), yaw)
            cmd = stand_command(*self._hold)
        else:
            self._hold = None
            cmd = self._manipulate(body, heading, in_contact, object_pose, object_vel, allocation, dt_s)
        self.last_base_command = cmd
        command = self.locomotion.update(body, joint_q, joint_dq, cmd, dt_s)
        return A1Output(self.mode, command, in_contact, plate_point, heading, False, self.force_limit_n)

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
        """The mode machine of approach, engage and push (``robot_agent.modes``), and its base command."""
        g = self.gains
        p, yaw = body.position[:2], float(body.rpy[2])
        target = contact_target(self.footprint, allocation, object_pose, object_vel, self.plate_reach_m,
                                g.standoff_m)  # fmt: skip
        n_w, t_w, c_vel, yaw_des = target.normal, target.tangent, target.contact_velocity, target.yaw_rad
        offsets = target.offsets(p, yaw)
        yaw_err, lateral = offsets.yaw_err_rad, offsets.lateral_m
        moved, on_face = self._faces.update(allocation.face, in_contact)
        if moved:
            self.mode = AgentMode.APPROACH
        self._no_contact_s = 0.0 if on_face else self._no_contact_s + dt_s
        self.mode = next_mode(self.mode, offsets, on_face, self._no_contact_s, g)

        if self.mode != AgentMode.PUSH:
            self._force_integral_n = 0.0
        yaw_rate = float(min(max(g.yaw_gain * yaw_err, -g.max_yaw_rate), g.max_yaw_rate)) + float(
            object_vel[2]
        )
        # the planar commands in plain floats (2-vectors: cheaper than numpy calls)
        p_x, p_y = p.tolist()
        (n_x, n_y), (t_x, t_y) = n_w.tolist(), t_w.tolist()
        cv_x, cv_y = c_vel.tolist()
        reaction = (0.0, 0.0)
        if self.mode == AgentMode.APPROACH:
            detour = detour_aim(
                target, offsets, self.footprint, object_pose, p, self._ring_margin_m, self._obstacles
            )
            pre_x, pre_y = (target.pre if detour is None else detour.aim).tolist()
            if detour is not None and detour.near:  # step out first, without sweeping the plate round
                yaw_des, yaw_rate = yaw, 0.0
            step_x, step_y = pre_x - p_x, pre_y - p_y
            distance = math.hypot(step_x, step_y)
            speed = min(g.max_speed_mps, g.approach_gain * distance)
            scale = speed / max(distance, 1e-9)
            velocity = (cv_x + scale * step_x, cv_y + scale * step_y)
            position = (pre_x, pre_y)
        elif self.mode == AgentMode.ENGAGE:
            velocity = (cv_x + g.engage_speed_mps * n_x, cv_y + g.engage_speed_mps * n_y)
            position = (p_x - lateral * t_x, p_y - lateral * t_y)
        else:
            force_n = max(allocation.force_n if allocation.active else 0.0, g.preload_n)
            press_n = self.contact.press_n
            reaction_n, self._force_integral_n = push_reaction_n(
                force_n, press_n, self._force_integral_n, in_contact, g, dt_s
            )
            reaction = reaction_state((reaction_n * n_x, reaction_n * n_y), self.model.mass_kg)
            shortfall = g.admittance_mps_per_n * (force_n - press_n)
            if press_n < g.contact.off_n:
                shortfall = max(shortfall, g.regain_speed_mps)
            closing = float(min(max(shortfall, -g.max_admittance_mps), g.max_admittance_mps))
            velocity = (cv_x + closing * n_x, cv_y + closing * n_y)
            speed = math.hypot(*velocity)
            if speed > g.max_push_speed_mps:
                scale = g.max_push_speed_mps / speed
                velocity = (velocity[0] * scale, velocity[1] * scale)
            position = (p_x - lateral * t_x, p_y - lateral * t_y)
        return BaseCommand(
            np.array(position), yaw_des, np.array(velocity), yaw_rate, TROT, np.array(reaction)
        )
