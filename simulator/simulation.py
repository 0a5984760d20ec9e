"""The simulated world: MuJoCo physics of the scenario, robots attached at run time, scheduled load drops.

This is the only place that holds ground truth. It knows nothing about Zenoh: the node feeds it commands and
spawn requests and publishes what it measures, so everything here is testable in-process and deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from protocol.errors import FieldError
from protocol.messages import ObjectState, RobotCommand, RobotState, SpawnReply, SpawnRequest, WorldInfo
from protocol.scenario import LoadDrop, Scenario
from simulator.robots import (
    CommandRejected,
    RobotSlot,
    SpawnError,
    motor_torque,
    parse_robot,
    set_initial_pose,
)
from simulator.touches import OBJECT_SUBJECT
from simulator.world import OBJECT_BODY, REFERENCE_SITE, add_load, build_world_spec, load_name, obstacle_name

DEFAULT_PHYSICS_DT_S = 0.001
DEFAULT_DECIMATION = 2  # physics steps per control tick: 500 Hz control on 1 kHz physics
DEFAULT_CONTROL_PERIOD_S = DEFAULT_PHYSICS_DT_S * DEFAULT_DECIMATION


@dataclass(frozen=True, slots=True)
class AttachedRobot:
    """A robot in the world: its MJCF, attached under ``robot_id/`` to a world frame of its own."""

    robot_id: str
    mjcf: str

    def add_to(self, spec: mujoco.MjSpec) -> None:
        frame = spec.worldbody.add_frame()
        frame.name = _mount_name(self.robot_id)
        frame.attach_body(
            mujoco.MjSpec.from_string(self.mjcf).worldbody.first_body(), f"{self.robot_id}/", ""
        )


@dataclass(frozen=True, slots=True)
class DroppedLoad:
    """A load dropped on the object: where it was released, in the world."""

    index: int
    drop: LoadDrop
    object_xpos: tuple[float, ...]  # (3,) the object's position at the drop
    object_xmat: tuple[float, ...]  # (9,) and its orientation
    object_height_m: float

    @property
    def name(self) -> str:
        """its body's name, ``load_<index>``"""
        return load_name(self.index)

    def describe(self) -> str:
        return f"{self.name} dropped ({self.drop.mass_kg} kg)"

    def add_to(self, spec: mujoco.MjSpec) -> None:
        add_load(
            spec,
            self.index,
            self.drop,
            np.array(self.object_xpos),
            np.array(self.object_xmat),
            self.object_height_m,
        )


Addition = AttachedRobot | DroppedLoad


@dataclass(frozen=True, slots=True)
class _GeomRoles:
    """Per geom of the world (each (ngeom,)): what it is to the contact measurements."""

    owner: np.ndarray
    """the index in ``Simulation.robots`` of the robot whose plate or foot it is (-1: none)"""
    plate: np.ndarray
    """whether it is a push plate"""
    foot: np.ndarray
    """which of its robot's feet it is (-1: none)"""
    body: np.ndarray
    """the index of the robot it belongs to, its push plate excluded (-1: none): what may bump the object"""
    is_object: np.ndarray
    """whether it is the object's"""
    robot: np.ndarray
    """the index of the robot it belongs to, its push plate included (-1: none)"""
    obstacle: np.ndarray
    """which of the scenario's obstacles it is (-1: none)"""

    @classmethod
    def empty(cls) -> _GeomRoles:
        none = np.zeros(0, int)
        return cls(none, np.zeros(0, bool), none, none, np.zeros(0, bool), none, none)


class Simulation:
    """One scenario's world, advanced one control tick (``decimation`` physics steps) at a time."""

    def __init__(
        self,
        scenario: Scenario,
        physics_dt_s: float = DEFAULT_PHYSICS_DT_S,
        decimation: int = DEFAULT_DECIMATION,
    ) -> None:
        if not 1e-5 <= physics_dt_s <= 0.01:
            raise FieldError("physics_dt_s", f"must be in [1e-5, 0.01], got {physics_dt_s}")
        if not 1 <= decimation <= 100:
            raise FieldError("decimation", f"must be in [1, 100], got {decimation}")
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
        self.additions: tuple[Addition, ...] = ()
        """what came into the world after its start, in order: the world is rebuilt from these"""
        self._pending_drops = list(scenario.events)
        self._loads = 0
        self.world_version = 0
        """counts the rebuilds: a measurement taken at another version saw other bodies"""
        self._roles_of: tuple[int, tuple[str, ...]] | None = None
        self._roles = _GeomRoles.empty()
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

    def _rebuild(self, additions: tuple[Addition, ...], gone_root: int = -1) -> None:
        """Compile a fresh world of the scenario plus ``additions``; every body kept carries its state over.

        A fresh spec each time, not one spec edited in place: MuJoCo keeps what was attached into a spec
        until the spec itself is freed, deleted bodies included (about 60 kB per pusher or A1), so a
        long-lived spec would grow with every robot that came and went. ``gone_root`` is the root body of a
        robot left out. Raises MuJoCo's ValueError if it does not compile, with the world unchanged.
        """
        spec = build_world_spec(self.scenario, self.physics_dt_s)
        for addition in additions:
            addition.add_to(spec)
        model = spec.compile()
        data = mujoco.MjData(model)
        carry_state(self.model, self.data, model, data, gone_root)
        mujoco.mj_forward(model, data)
        self.spec, self.model, self.data, self.additions = spec, model, data, additions
        self._resolve()
        self.world_version += 1

    # --- robots -------------------------------------------------------------------------------------------

    def add_robot(self, request: SpawnRequest) -> SpawnReply:
        """Attach the requested robot at its initial pose; raise SpawnError naming what is wrong."""
        if request.robot_id in self.robots:
            raise SpawnError("spawn_request.robot_id", f"robot id {request.robot_id!r} is already taken")
        slot = parse_robot(request.robot_id, request.kind, request.mjcf, self.step)
        try:
            self._rebuild((*self.additions, AttachedRobot(request.robot_id, request.mjcf)))
        except ValueError as exc:  # MuJoCo's parser and compiler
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
            command_key=slot.key.hex(),
            joint_names=slot.joint_names,
            torque_limits=tuple(slot.torque_limits),
        )

    def remove_robot(self, robot_id: str) -> None:
        """Take a departed robot's bodies out of the world (the rest keeps its state)."""
        slot = self.robots.pop(robot_id)
        self.departed[robot_id] = slot
        kept = tuple(
            a for a in self.additions if not (isinstance(a, AttachedRobot) and a.robot_id == robot_id)
        )
        self._rebuild(kept, gone_root=slot.root_body)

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

    def advance(self) -> list[DroppedLoad]:
        """One control tick: due load drops, then ``decimation`` physics steps; returns the loads dropped."""
        dropped = []
        while self._pending_drops and self._pending_drops[0].at_s <= self.sim_time_s + 1e-9:
            drop = self._pending_drops.pop(0)
            obj = self.data.body(self._object_body)
            load = DroppedLoad(
                self._loads, drop, tuple(obj.xpos), tuple(obj.xmat), self.scenario.object.size[2]
            )
            self._rebuild((*self.additions, load))
            self._loads += 1
            dropped.append(load)
        # the whole team's motors at once: one gather and one law per physics step, not one per robot
        slots = list(self.robots.values())
        if slots:
            qpos_adr = np.concatenate([s.qpos_adr for s in slots])
            dof_adr = np.concatenate([s.dof_adr for s in slots])
            actuators = np.concatenate([s.actuator_ids for s in slots])
            limits = np.concatenate([s.torque_limits for s in slots])
            command = np.concatenate([s.motor_command() for s in slots], axis=1)  # (5, n_team)
        for _ in range(self.decimation):
            if slots:
                q, dq = self.data.qpos[qpos_adr], self.data.qvel[dof_adr]
                self.data.ctrl[actuators] = motor_torque(command, q, dq, limits)
            mujoco.mj_step(self.model, self.data)
        self.step += 1
        return dropped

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

    def _contact_roles(self) -> _GeomRoles:
        """What each geom of the world is to the contact measurements. Cached per world."""
        if self._roles_of != (self.world_version, tuple(self.robots)):
            m = self.model
            owner = np.full(m.ngeom, -1)
            plate = np.zeros(m.ngeom, bool)
            foot = np.full(m.ngeom, -1)
            body = np.full(m.ngeom, -1)
            roots = m.body_rootid[m.geom_bodyid]
            for index, slot in enumerate(self.robots.values()):
                body[roots == slot.root_body] = index
                for g in slot.plate_geoms:
                    owner[g], plate[g], body[g] = index, True, -1
                for k, g in enumerate(slot.foot_geoms):
                    owner[g], foot[g] = index, k
            robot = body.copy()
            robot[plate] = owner[plate]
            obstacle = np.full(m.ngeom, -1)
            for index in range(len(self.scenario.obstacles)):
                obstacle[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, obstacle_name(index))] = index
            is_object = m.geom_bodyid == self._object_body
            self._roles = _GeomRoles(owner, plate, foot, body, is_object, robot, obstacle)
            self._roles_of = (self.world_version, tuple(self.robots))
        return self._roles

    def body_touches(self) -> dict[str, str]:
        """The robots any of whose geoms but the push plate touches the object now: robot id -> the name of
        one such geom (the first contact's, without the robot's prefix)."""
        roles = self._contact_roles()
        body = roles.body
        pairs = self.data.contact.geom[: self.data.ncon]  # (ncon, 2)
        if not len(pairs):
            return {}
        touches: dict[str, str] = {}
        ids = list(self.robots)
        for a, b in pairs[(roles.is_object[pairs].any(axis=1)) & ((body[pairs] >= 0).any(axis=1))].tolist():
            mine = a if body[a] >= 0 else b
            robot = ids[int(body[mine])]
            if robot not in touches:
                name = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, mine) or f"geom {mine}"
                touches[robot] = name.removeprefix(f"{robot}/")
        return touches

    def obstacle_touches(self) -> dict[str, int]:
        """What touches an obstacle now: a robot's id (any of its geoms, push plate included), or
        ``OBJECT_SUBJECT`` for the object and the loads dropped on it -> the index of one obstacle it touches
        (the first contact's)."""
        if not self.scenario.obstacles:
            return {}
        roles = self._contact_roles()
        pairs = self.data.contact.geom[: self.data.ncon]  # (ncon, 2)
        touches: dict[str, int] = {}
        ids = list(self.robots)
        for a, b in pairs[(roles.obstacle[pairs] >= 0).any(axis=1)].tolist():
            index, other = (
                (int(roles.obstacle[a]), b) if roles.obstacle[a] >= 0 else (int(roles.obstacle[b]), a)
            )
            # all else that moves is the object or a load on it (the terrain is fixed to the world, as the
            # obstacles are, and never collides with them)
            who = ids[int(roles.robot[other])] if roles.robot[other] >= 0 else OBJECT_SUBJECT
            touches.setdefault(who, index)
        return touches

    def _contact_forces(self, ids: list[str]) -> list[tuple[np.ndarray, np.ndarray]]:
        """Each of robots ``ids``' net world-frame force on its push plate (3,) and the normal force on each
        of its feet (n_feet,), from one pass over the world's contacts.

        With elliptic cones a contact's force in its own frame is ``efc_force[efc_address : +dim]`` (what
        ``mj_contactForce`` copies), normal first; the contact frame's normal points from geom1 to geom2.
        """
        roles = self._contact_roles()
        owner, plate, foot = roles.owner, roles.plate, roles.foot
        index = {robot_id: i for i, robot_id in enumerate(self.robots)}
        wanted = np.zeros(len(index) + 1, bool)  # by owner; the last entry is owner -1, no robot's
        wanted[[index[r] for r in ids]] = True
        owner = np.where(wanted[owner], owner, -1)
        slots = list(self.robots.values())
        plates = [np.zeros(3) for _ in slots]
        feet = [np.zeros(len(slot.foot_geoms)) for slot in slots]
        contact = self.data.contact
        pairs = contact.geom  # (ncon, 2)
        mine = (owner[pairs] >= 0).any(axis=1) & (contact.efc_address >= 0)
        if not mine.any():
            return [(plates[index[r]], feet[index[r]]) for r in ids]
        rows = np.flatnonzero(mine)
        adr = contact.efc_address[rows]
        normal = self.data.efc_force[adr]  # (m,)
        for side in (0, 1):
            g = pairs[rows, side]
            on_foot = (foot[g] >= 0) & (owner[g] >= 0)
            for r, k, f in zip(owner[g][on_foot], foot[g][on_foot], normal[on_foot], strict=True):
                feet[r][k] += f
        frames = contact.frame[rows]  # (m, 9)
        dims = contact.dim[rows]
        for j in np.flatnonzero(plate[pairs[rows]].any(axis=1)).tolist():
            local = np.zeros(3)
            n = min(int(dims[j]), 3)
            local[:n] = self.data.efc_force[adr[j] : adr[j] + n]
            world = frames[j].reshape(3, 3).T @ local
            g1, g2 = pairs[rows[j]]
            if plate[g2] and owner[g2] >= 0:  # the force acts on geom2 along the normal, on geom1 against it
                plates[owner[g2]] += world
            if plate[g1] and owner[g1] >= 0:
                plates[owner[g1]] -= world
        return [(plates[index[r]], feet[index[r]]) for r in ids]

    def robot_states(self, ids: Sequence[str] | None = None) -> list[RobotState]:
        """The states of robots ``ids`` (every robot's, in ``robots`` order, when None), their contacts read
        in one pass."""
        ids = list(self.robots) if ids is None else list(ids)
        states = []
        vel = np.empty(6)
        for robot_id, (plate, feet) in zip(ids, self._contact_forces(ids), strict=True):
            slot = self.robots[robot_id]
            body = self.data.body(slot.root_body)
            mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, slot.root_body, vel, 0)
            gyro = body.xmat.reshape(3, 3).T @ vel[:3]
            states.append(RobotState(
                robot_id=robot_id, step=self.step, sim_time_s=self.sim_time_s, base_position=body.xpos,
                base_quat=body.xquat, base_lin_vel=vel[3:], base_ang_vel=gyro,
                joint_q=self.data.qpos[slot.qpos_adr], joint_dq=self.data.qvel[slot.dof_adr],
                joint_tau=self.data.actuator_force[slot.actuator_ids], foot_force=feet, plate_force=plate,
            ))  # fmt: skip
        return states

    def robot_state(self, robot_id: str) -> RobotState:
        """One robot's state (``robot_states`` reads several at once)."""
        return self.robot_states((robot_id,))[0]

    def world_info(self, lockstep: bool = True) -> WorldInfo:
        return WorldInfo(
            step=self.step,
            physics_dt_s=self.physics_dt_s,
            control_period_s=self.control_period_s,
            lockstep=lockstep,
            footprint_about_p=self.scenario.object.footprint_about_p(),
            object_height_m=self.scenario.object.size[2],
            object_pose=self.object_state().pose,
            robots=tuple(self.robots),
            obstacle_shapes=tuple(o.shape.value for o in self.scenario.obstacles),
            obstacle_geometry=tuple(v for o in self.scenario.obstacles for v in o.geometry()),
        )


def _mount_name(robot_id: str) -> str:
    """The name of the world frame a robot is attached to (no robot's own, prefixed, name has a colon)."""
    return f"mount:{robot_id}"


def carry_state(
    old_model: mujoco.MjModel,
    old_data: mujoco.MjData,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    gone_root: int = -1,
) -> None:
    """Copy time and the state of every body, joint and actuator from the old world into a rebuilt one.

    The rebuilt world holds the old one's bodies in the same order, less the tree under ``gone_root``
    (a departed robot), plus any new ones after them, which keep their initial state. Raises RuntimeError
    if a body or joint does not line up with its namesake: that would be a bug here, not bad input.
    """
    data.time = old_data.time
    bodies = [b for b in range(1, old_model.nbody) if old_model.body_rootid[b] != gone_root]
    for new, old in enumerate(bodies, start=1):
        _check_same(old_model, model, mujoco.mjtObj.mjOBJ_BODY, old, new)
        data.xfrc_applied[new] = old_data.xfrc_applied[old]
    joints = [j for j in range(old_model.njnt) if old_model.body_rootid[old_model.jnt_bodyid[j]] != gone_root]
    for new, old in enumerate(joints):
        _check_same(old_model, model, mujoco.mjtObj.mjOBJ_JOINT, old, new)
        nq, nv = _JOINT_SIZES[int(model.jnt_type[new])]
        qa, qb = old_model.jnt_qposadr[old], model.jnt_qposadr[new]
        va, vb = old_model.jnt_dofadr[old], model.jnt_dofadr[new]
        data.qpos[qb : qb + nq] = old_data.qpos[qa : qa + nq]
        for field in ("qvel", "qacc_warmstart", "qfrc_applied"):
            getattr(data, field)[vb : vb + nv] = getattr(old_data, field)[va : va + nv]
    actuators = [
        a
        for a in range(old_model.nu)
        if old_model.body_rootid[old_model.jnt_bodyid[old_model.actuator_trnid[a, 0]]] != gone_root
    ]
    for new, old in enumerate(actuators):
        _check_same(old_model, model, mujoco.mjtObj.mjOBJ_ACTUATOR, old, new)
        data.ctrl[new] = old_data.ctrl[old]
        n, a, b = old_model.actuator_actnum[old], old_model.actuator_actadr[old], model.actuator_actadr[new]
        data.act[b : b + n] = old_data.act[a : a + n]


def _check_same(
    old_model: mujoco.MjModel, model: mujoco.MjModel, kind: mujoco.mjtObj, old: int, new: int
) -> None:
    old_name, new_name = mujoco.mj_id2name(old_model, kind, old), mujoco.mj_id2name(model, kind, new)
    if old_name != new_name:
        raise RuntimeError(
            f"the rebuilt world's {kind.name} {new} ({new_name}) is not the old {old} ({old_name})"
        )


_JOINT_SIZES = {
    int(mujoco.mjtJoint.mjJNT_FREE): (7, 6),
    int(mujoco.mjtJoint.mjJNT_BALL): (4, 3),
    int(mujoco.mjtJoint.mjJNT_SLIDE): (1, 1),
    int(mujoco.mjtJoint.mjJNT_HINGE): (1, 1),
}
"""(qpos, qvel) sizes of each joint type"""
