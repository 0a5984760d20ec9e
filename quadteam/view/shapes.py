"""A robot's real geometry, posed at its measured joint angles, as Foxglove scene primitives.

Each robot kind's own MJCF (the one its agent spawns) is compiled once here; a :class:`RobotState` sets its
actuated joints, MuJoCo's forward kinematics places every geom relative to the root body, and the state's
measured base pose (``base_position``, ``base_quat``) puts the whole robot in the world. Boxes, spheres,
cylinders and capsules (a cylinder between two spheres) are drawn; other geom types are counted in
``skipped`` (the kinds shipped here have none).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    Pose,
    Quaternion,
    SpherePrimitive,
    Vector3,
)

from protocol.errors import FieldError
from protocol.messages import RobotState

_BOX, _SPHERE, _CAPSULE, _CYLINDER = (
    int(t)
    for t in (
        mujoco.mjtGeom.mjGEOM_BOX,
        mujoco.mjtGeom.mjGEOM_SPHERE,
        mujoco.mjtGeom.mjGEOM_CAPSULE,
        mujoco.mjtGeom.mjGEOM_CYLINDER,
    )
)


def quat_xyzw(quat_wxyz: np.ndarray) -> Quaternion:
    """A MuJoCo quaternion (w, x, y, z) as Foxglove's, which puts w last."""
    w, x, y, z = (float(v) for v in quat_wxyz)
    return Quaternion(x=x, y=y, z=z, w=w)


def pose(position: np.ndarray, quat_wxyz: np.ndarray) -> Pose:
    """A Foxglove pose from a position (3,) and a MuJoCo quaternion (4,), w first."""
    x, y, z = (float(v) for v in position)
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=quat_xyzw(quat_wxyz))


def compose(
    position_a: np.ndarray, quat_a: np.ndarray, position_b: np.ndarray, quat_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Frame b given in frame a, expressed in a's parent: (position (3,), quaternion (4,), w first)."""
    rotated = np.zeros(3)
    mujoco.mju_rotVecQuat(rotated, position_b, quat_a)
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, quat_a, quat_b)
    return position_a + rotated, quat


@dataclass(slots=True)
class Primitives:
    """The primitives of one posed robot, ready for a ``SceneEntity``."""

    cubes: list[CubePrimitive] = field(default_factory=list)
    spheres: list[SpherePrimitive] = field(default_factory=list)
    cylinders: list[CylinderPrimitive] = field(default_factory=list)


class RobotShapes:
    """One robot kind's kinematic model: :meth:`primitives` poses its geoms for a measured state."""

    def __init__(self, mjcf: str) -> None:
        self._model = mujoco.MjModel.from_xml_string(mjcf)
        self._data = mujoco.MjData(self._model)
        model = self._model
        joints = model.actuator_trnid[: model.nu, 0]
        self._qpos_adr = model.jnt_qposadr[joints].copy()
        self.joint_count = int(model.nu)
        # the root: the one body below the worldbody (the MJCF contract of simulator/robots.py)
        below_world = (model.body_parentid == 0) & (np.arange(model.nbody) > 0)
        self._root = int(np.flatnonzero(below_world)[0])
        drawn = (_BOX, _SPHERE, _CAPSULE, _CYLINDER)
        self._geoms = [g for g in range(model.ngeom) if int(model.geom_type[g]) in drawn]
        self.skipped = model.ngeom - len(self._geoms)

    def primitives(
        self, state: RobotState, tint: tuple[float, float, float, float] | None = None
    ) -> Primitives:
        """The robot's geoms in the world frame; ``tint`` (r, g, b, a) replaces the MJCF's colours.

        Raises ValueError if the state's joint count is not this kind's.
        """
        if len(state.joint_q) != self.joint_count:
            raise FieldError(
                f"robot_state[{state.robot_id}].joint_q",
                f"{len(state.joint_q)} joint angles, its kind has {self.joint_count}",
            )
        model, data = self._model, self._data
        data.qpos[self._qpos_adr] = state.joint_q
        mujoco.mj_kinematics(model, data)
        # geoms relative to the root body, then placed at the measured base pose
        root_inv = np.zeros(4)
        mujoco.mju_negQuat(root_inv, data.xquat[self._root])
        root_pos = data.xpos[self._root]
        base_pos = np.asarray(state.base_position, float)
        base_quat = np.asarray(state.base_quat, float)
        out = Primitives()
        geom_quat = np.zeros(4)
        for g in self._geoms:
            mujoco.mju_mat2Quat(geom_quat, data.geom_xmat[g])
            local_pos, local_quat = compose(np.zeros(3), root_inv, data.geom_xpos[g] - root_pos, geom_quat)
            world_pos, world_quat = compose(base_pos, base_quat, local_pos, local_quat)
            r, g_, b, a = tint if tint is not None else (float(v) for v in model.geom_rgba[g])
            color = Color(r=r, g=g_, b=b, a=a)
            size = model.geom_size[g]
            kind = int(model.geom_type[g])
            if kind == _BOX:
                out.cubes.append(
                    CubePrimitive(pose=pose(world_pos, world_quat), size=_vec(2 * size), color=color)
                )
            elif kind == _SPHERE:
                out.spheres.append(_sphere(world_pos, world_quat, size[0], color))
            else:  # cylinder or capsule: both along the geom's z axis, as Foxglove's cylinder
                radius, half = float(size[0]), float(size[1])
                out.cylinders.append(
                    CylinderPrimitive(
                        pose=pose(world_pos, world_quat),
                        size=Vector3(x=2 * radius, y=2 * radius, z=2 * half),
                        bottom_scale=1.0,
                        top_scale=1.0,
                        color=color,
                    )
                )
                if kind == _CAPSULE:
                    for sign in (-1.0, 1.0):
                        end, _ = compose(world_pos, world_quat, np.array([0.0, 0.0, sign * half]), world_quat)
                        out.spheres.append(_sphere(end, world_quat, radius, color))
        return out


def _vec(values: np.ndarray) -> Vector3:
    x, y, z = (float(v) for v in values)
    return Vector3(x=x, y=y, z=z)


def _sphere(position: np.ndarray, quat: np.ndarray, radius: float, color: Color) -> SpherePrimitive:
    diameter = 2 * float(radius)
    return SpherePrimitive(
        pose=pose(position, quat), size=Vector3(x=diameter, y=diameter, z=diameter), color=color
    )
