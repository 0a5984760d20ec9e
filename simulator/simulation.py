"""The simulated world: MuJoCo physics of the scenario, robots attached at run time, scheduled load drops.

This is the only place that holds ground truth. It knows nothing about Zenoh: the node feeds it commands and
spawn requests and publishes what it measures, so everything here is testable in-process and deterministic.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from protocol.messages import ObjectState, RobotCommand, RobotState, SpawnReply, SpawnRequest, WorldInfo
from protocol.scenario import Scenario
from simulator.robots import (
    CommandRejected,
    RobotSlot,
    SpawnError,
    motor_torque,
    parse_robot,
    set_initial_pose,
)
from simulator.world import OBJECT_BODY, REFERENCE_SITE, add_load, build_world_spec

DEFAULT_PHYSICS_DT_S = 0.001
DEFAULT_DECIMATION = 2  # physics steps per control tick: 500 Hz control on 1 kHz physics


class Simulation:
    """One scenario's world, advanced one control tick (``decimation`` physics steps) at a time."""

    def __init__(
        self,
        scenario: Scenario,
        physics_dt_s: float = DEFAULT_PHYSICS_DT_S,
        decimation: int = DEFAULT_DECIMATION,
    ) -> None:
        if not 1e-5 <= physics_dt_s <= 0.01:
            raise ValueError(f"physics_dt_s must be in [1e-5, 0.01], got {physics_dt_s}")
        if not 1 <= decimation <= 100:
            raise ValueError(f"decimation must be in [1, 100], got {decimation}")
        self.scenario = scenario
        self.physics_dt_s = physics_dt_s
        self.decimation = decimation
        self.spec = build_world_spec(scenario, physics_dt_s)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, self.data)
        self.step = 0
        self.robots: dict[str, RobotSlot] = {}
        self.departed: dict[str, RobotSlot] = {}
        self._pending_drops = list(scenario.events)
        self._loads = 0
        self._resolve()

    @property
    def control_period_s(self) -> float:
        return self.physics_dt_s * self.decimation

    @property
    def sim_time_s(self) -> float:
        return self.step * self.control_period_s

    def _resolve(self) -> None:
        m = self.model
        self._object_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
        self._p_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, REFERENCE_SITE)
        for slot in self.robots.values():
            slot.resolve(m)

    def _recompile(self) -> None:
        # MjSpec.recompile maps the state of every body already in the world onto the new model
        self.model, self.data = self.spec.recompile(self.model, self.data)
        self._resolve()

    # --- robots -------------------------------------------------------------------------------------------

    def add_robot(self, request: SpawnRequest) -> SpawnReply:
        """Attach the requested robot at its initial pose; raise SpawnError naming what is wrong."""
        if request.robot_id in self.robots:
            raise SpawnError("spawn_request.robot_id", f"robot id {request.robot_id!r} is already taken")
        robot_spec, slot = parse_robot(request.robot_id, request.kind, request.mjcf, self.step)
        root = robot_spec.worldbody.first_body()
        frame = self.spec.worldbody.add_frame()
        frame.name = _mount_name(request.robot_id)
        frame.attach_body(root, f"{request.robot_id}/", "")
        try:
            self._recompile()
        except Exception as exc:
            self.spec.delete(frame)
            raise SpawnError("spawn_request.mjcf", f"does not compile into the world: {exc}") from None
        self.robots[request.robot_id] = slot
        slot.resolve(self.model)
        set_initial_pose(self.model, self.data, slot, request.initial_pose)
        mujoco.mj_forward(self.model, self.data)
        return SpawnReply(
            robot_id=request.robot_id,
            accepted=True,
            reason="",
            step=self.step,
            command_token=slot.token,
            joint_names=slot.joint_names,
            torque_limits=tuple(slot.torque_limits),
        )

    def remove_robot(self, robot_id: str) -> None:
        """Take a departed robot's bodies out of the world (the rest keeps its state)."""
        slot = self.robots.pop(robot_id)
        self.departed[robot_id] = slot
        self.spec.delete(self.spec.body(slot.root_name(self.model)))
        # the frame the robot was attached to outlives its body: left in, every departure would grow the spec
        self.spec.delete(self.spec.frame(_mount_name(robot_id)))
        self._recompile()

    def damp_robot(self, robot_id: str) -> None:
        """Put ``robot_id``'s motors in damping mode until its next command (its agent stopped answering)."""
        self.robots[robot_id].damp()

    def apply_command(self, command: RobotCommand) -> None:
        """Hold ``command`` for its robot's motors; raise CommandRejected naming what is wrong."""
        slot = self.robots.get(command.robot_id)
        if slot is None:
            raise CommandRejected("robot_command.robot_id", f"no robot {command.robot_id!r} in the world")
        slot.hold(command)

    # --- time ---------------------------------------------------------------------------------------------

    def advance(self) -> list[str]:
        """One control tick: due load drops, then ``decimation`` physics steps; returns what it dropped."""
        events = []
        while self._pending_drops and self._pending_drops[0].at_s <= self.sim_time_s + 1e-9:
            drop = self._pending_drops.pop(0)
            obj = self.data.body(self._object_body)
            name = add_load(
                self.spec, self._loads, drop, obj.xpos.copy(), obj.xmat.copy(), self.scenario.object.size[2]
            )
            self._loads += 1
            self._recompile()
            events.append(f"{name} dropped ({drop.mass_kg} kg)")
        for _ in range(self.decimation):
            for slot in self.robots.values():
                q = self.data.qpos[slot.qpos_adr]
                dq = self.data.qvel[slot.dof_adr]
                self.data.ctrl[slot.actuator_ids] = motor_torque(slot.command, q, dq, slot.torque_limits)
            mujoco.mj_step(self.model, self.data)
        self.step += 1
        return events

    # --- measurements -------------------------------------------------------------------------------------

    def object_state(self) -> ObjectState:
        """The object's planar pose and velocity at p, as a motion-capture system would measure them."""
        site = self.data.site(self._p_site)
        xmat = site.xmat.reshape(3, 3)
        vel = np.empty(6)  # [angular; linear], world orientation, at the site
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self._p_site, vel, 0)
        return ObjectState(
            step=self.step,
            sim_time_s=self.sim_time_s,
            pose=(site.xpos[0], site.xpos[1], math.atan2(xmat[1, 0], xmat[0, 0])),
            velocity=(vel[3], vel[4], vel[2]),
        )

    def _contact_forces(self, slot: RobotSlot) -> tuple[np.ndarray, np.ndarray]:
        """Net world-frame force on the push plate (3,) and the normal force on each foot (n_feet,)."""
        plate = np.zeros(3)
        feet = np.zeros(len(slot.foot_geoms))
        local = np.empty(6)
        for i in range(self.data.ncon):
            contact = self.data.contact[i]
            g1, g2 = contact.geom1, contact.geom2
            on_plate = g1 in slot.plate_geoms or g2 in slot.plate_geoms
            foot = (
                slot.foot_geoms.index(g1)
                if g1 in slot.foot_geoms
                else (slot.foot_geoms.index(g2) if g2 in slot.foot_geoms else -1)
            )
            if not on_plate and foot < 0:
                continue
            mujoco.mj_contactForce(self.model, self.data, i, local)
            if foot >= 0:
                feet[foot] += local[0]
            if on_plate:
                # the contact frame's normal points from geom1 to geom2; the force acts on geom2 along it
                world = contact.frame.reshape(3, 3).T @ local[:3]
                plate += world if g2 in slot.plate_geoms else -world
        return plate, feet

    def robot_state(self, robot_id: str) -> RobotState:
        slot = self.robots[robot_id]
        body = self.data.body(slot.root_body)
        vel = np.empty(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, slot.root_body, vel, 0)
        gyro = body.xmat.reshape(3, 3).T @ vel[:3]
        plate, feet = self._contact_forces(slot)
        return RobotState(
            robot_id=robot_id,
            step=self.step,
            sim_time_s=self.sim_time_s,
            base_position=body.xpos,
            base_quat=body.xquat,
            base_lin_vel=vel[3:],
            base_ang_vel=gyro,
            joint_q=self.data.qpos[slot.qpos_adr],
            joint_dq=self.data.qvel[slot.dof_adr],
            joint_tau=self.data.actuator_force[slot.actuator_ids],
            foot_force=feet,
            plate_force=plate,
        )

    def world_info(self, lockstep: bool = True) -> WorldInfo:
        return WorldInfo(
            step=self.step,
            physics_dt_s=self.physics_dt_s,
            control_period_s=self.control_period_s,
            lockstep=lockstep,
            footprint_about_p=self.scenario.object.footprint_about_p(),
            object_height_m=self.scenario.object.size[2],
            robots=tuple(self.robots),
        )


def _mount_name(robot_id: str) -> str:
    """The name of the world frame a robot is attached to (no robot's own, prefixed, name has a colon)."""
    return f"mount:{robot_id}"
