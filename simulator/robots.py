"""Robots as the simulator sees them: an MJCF from the agent, attached under the robot id's prefix.

The contract a robot's MJCF meets (checked here, with an error naming what is wrong):
- exactly one root body below the worldbody, described at the world origin facing +x;
- its root is either free (a freejoint) or planar (slide x, slide y, hinge z as its first three joints);
- one ``motor`` actuator per actuated joint (hinge or slide), on that joint, with a ``ctrlrange`` that is the
  motor's torque (or force) limit; the actuators' order is the joint order of states and commands;
- geoms named ``push_plate*`` form the push plate, geoms named ``foot*`` are the feet, in the order given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from protocol.command_mac import CommandKey
from protocol.errors import FieldError
from protocol.messages import RobotCommand
from simulator.mjcf_guard import MjcfRefused, check_untrusted_mjcf
from simulator.world import yaw_quat

MAX_ROBOT_BODIES = 64
DAMPING_PER_LIMIT_S = 0.1
"""a motor in damping mode applies ``-kd dq``, ``kd`` = its torque limit times this (A1: 3.35 N m s/rad)"""
_FREE, _SLIDE, _HINGE = (
    int(t) for t in (mujoco.mjtJoint.mjJNT_FREE, mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE)
)


class SpawnError(FieldError):
    """A spawn request was refused; ``field`` names the part of the request that is wrong."""


class CommandRejected(FieldError):
    """A robot command was refused (unknown robot, wrong MAC, a replay, wrong joint count)."""


class CommandReplayed(CommandRejected):
    """A command, with a valid MAC, for a step at or before the last one accepted for its robot."""


@dataclass(slots=True)
class RobotSlot:
    """Indices of one attached robot in the compiled model, its command key and its held command."""

    robot_id: str
    kind: str
    key: CommandKey
    spawned_step: int
    joint_names: tuple[str, ...]
    torque_limits: np.ndarray  # (n,)
    root_body: int = -1
    qpos_adr: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # (n,)
    dof_adr: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # (n,)
    actuator_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # (n,)
    plate_geoms: frozenset[int] = frozenset()
    foot_geoms: tuple[int, ...] = ()
    contact_geom: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # (ngeom,): plate or foot
    command: np.ndarray | None = None  # (5, n): q, dq, kp, kd, tau; None until the first command
    last_command_step: int = -1
    root_free: bool = False

    def resolve(self, model: mujoco.MjModel) -> None:
        """Look up this robot's indices in a (re)compiled model."""
        prefix = f"{self.robot_id}/"
        self.actuator_ids = np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, prefix + n) for n in self.joint_names]
        )
        joints = model.actuator_trnid[self.actuator_ids, 0]
        self.qpos_adr = model.jnt_qposadr[joints].copy()
        self.dof_adr = model.jnt_dofadr[joints].copy()
        self.root_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, self.root_name(model))
        names = [(g, mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "") for g in range(model.ngeom)]
        mine = [(g, n[len(prefix) :]) for g, n in names if n.startswith(prefix)]
        self.plate_geoms = frozenset(g for g, n in mine if n.startswith("push_plate"))
        self.foot_geoms = tuple(g for g, n in mine if n.startswith("foot"))
        self.contact_geom = np.zeros(model.ngeom, bool)
        self.contact_geom[[*self.plate_geoms, *self.foot_geoms]] = True

    def motor_command(self) -> np.ndarray:
        """(5, n) rows q, dq, kp, kd, tau its motors apply: the held command, all zero (no torque) before
        its first."""
        return self.command if self.command is not None else np.zeros((5, len(self.joint_names)))

    def root_name(self, model: mujoco.MjModel) -> str:
        for b in range(1, model.nbody):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or ""
            if name.startswith(f"{self.robot_id}/") and model.body_parentid[b] == 0:
                return name
        raise KeyError(self.robot_id)

    def hold(self, command: RobotCommand) -> None:
        """Check ``command`` against this robot and keep it as the one its motors apply.

        Its MAC must be the spawner's key's; its step must be newer than the last accepted one, so a command
        seen on the wire (by any subscriber, or in a log) cannot be sent again to drive the robot.
        """
        if not self.key.verifies(command):
            raise CommandRejected(
                "robot_command.mac", f"not signed with the key granted to {self.robot_id!r}'s spawner"
            )
        if command.step <= self.last_command_step:
            raise CommandReplayed(
                "robot_command.step",
                f"step {command.step} is not after {self.robot_id!r}'s last accepted command "
                f"(step {self.last_command_step}): a replay",
            )
        n = len(self.joint_names)
        if len(command.q) != n:
            raise CommandRejected(
                "robot_command.q", f"{self.robot_id!r} has {n} joints, command has {len(command.q)}"
            )
        self.command = np.array([command.q, command.dq, command.kp, command.kd, command.tau])  # (5, n)
        self.last_command_step = command.step

    def damp(self) -> None:
        """Motors to damping mode, as a motor driver's watchdog does when commands stop coming: no position
        target, no feed-forward, only ``-kd dq``; a robot whose controller hangs must not keep pushing."""
        n = len(self.joint_names)
        zeros = np.zeros(n)
        self.command = np.array([zeros, zeros, zeros, DAMPING_PER_LIMIT_S * self.torque_limits, zeros])


def motor_torque(command: np.ndarray | None, q: np.ndarray, dq: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """The motor driver's law ``tau = tau_ff + kp (q_des - q) + kd (dq_des - dq)``, clipped to ``+-limit``.

    command: (5, n) rows q_des, dq_des, kp, kd, tau_ff; None means the motors are off (zero torque).
    """
    if command is None:
        return np.zeros_like(q)
    q_des, dq_des, kp, kd, tau_ff = command
    return np.clip(tau_ff + kp * (q_des - q) + kd * (dq_des - dq), -limit, limit)  # (n,)


def parse_robot(robot_id: str, kind: str, mjcf: str, step: int) -> RobotSlot:
    """Parse and check a robot's MJCF against the contract above; raise SpawnError naming the problem.

    It is untrusted input: ``check_untrusted_mjcf`` refuses what would make MuJoCo read a file first.
    """
    try:
        check_untrusted_mjcf(mjcf)
    except MjcfRefused as exc:
        raise SpawnError(exc.field, exc.problem) from None
    try:
        spec = mujoco.MjSpec.from_string(mjcf)
        model = spec.compile()
    except Exception as exc:  # MuJoCo's parser and compiler raise ValueError with a line number
        raise SpawnError("spawn_request.mjcf", f"not a valid MJCF: {exc}") from None
    roots = [b for b in range(1, model.nbody) if model.body_parentid[b] == 0]
    if len(roots) != 1:
        raise SpawnError("spawn_request.mjcf", f"needs exactly one root body, found {len(roots)}")
    if model.nbody - 1 > MAX_ROBOT_BODIES:
        raise SpawnError(
            "spawn_request.mjcf", f"{model.nbody - 1} bodies exceed the limit of {MAX_ROBOT_BODIES}"
        )
    root = roots[0]
    root_joints = [j for j in range(model.njnt) if model.jnt_bodyid[j] == root]
    types = [int(model.jnt_type[j]) for j in root_joints]
    free = bool(types) and types[0] == _FREE
    planar = (
        len(types) >= 3
        and types[:3] == [_SLIDE, _SLIDE, _HINGE]
        and np.allclose(model.jnt_axis[root_joints[:3]], np.eye(3))
    )
    if not (free or planar):
        raise SpawnError(
            "spawn_request.mjcf",
            "the root body needs a freejoint or planar joints (slide x, slide y, hinge z)",
        )
    actuated = [j for j in range(model.njnt) if int(model.jnt_type[j]) in (_HINGE, _SLIDE)]
    if model.nu != len(actuated):
        raise SpawnError(
            "spawn_request.mjcf",
            f"needs one motor per hinge/slide joint: {len(actuated)} joints, {model.nu} actuators",
        )
    names, limits = [], []
    for a in range(model.nu):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or ""
        if not name:
            raise SpawnError(f"spawn_request.mjcf.actuator[{a}]", "needs a name")
        if (
            int(model.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT)
            or model.actuator_gainprm[a, 0] != 1.0
            or int(model.actuator_biastype[a]) != int(mujoco.mjtBias.mjBIAS_NONE)
            or model.actuator_gear[a, 0] != 1.0
        ):
            raise SpawnError(
                f"spawn_request.mjcf.actuator[{a}]", f"{name!r} must be a motor on a joint (gear 1)"
            )
        lo, hi = model.actuator_ctrlrange[a]
        if not model.actuator_ctrllimited[a] or lo != -hi or hi <= 0:
            raise SpawnError(
                f"spawn_request.mjcf.actuator[{a}]", f"{name!r} needs a symmetric ctrlrange: its torque limit"
            )
        names.append(name)
        limits.append(hi)
    slot = RobotSlot(
        robot_id=robot_id,
        kind=kind,
        key=CommandKey.generate(),
        spawned_step=step,
        joint_names=tuple(names),
        torque_limits=np.array(limits),
        root_free=free,
    )
    return slot


def set_initial_pose(
    model: mujoco.MjModel, data: mujoco.MjData, slot: RobotSlot, pose: tuple[float, ...]
) -> None:
    """Place a freshly attached robot at world ``pose`` = (x, y, yaw), keeping its described height."""
    x, y, yaw = pose
    body = slot.root_body
    if slot.root_free:
        jnt = model.body_jntadr[body]
        adr = model.jnt_qposadr[jnt]
        data.qpos[adr : adr + 2] = (x, y)
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, yaw_quat(yaw), data.qpos[adr + 3 : adr + 7].copy())
        data.qpos[adr + 3 : adr + 7] = quat
    else:
        adr = model.jnt_qposadr[model.body_jntadr[body]]
        data.qpos[adr : adr + 3] = (x, y, math.remainder(yaw, 2 * math.pi))
