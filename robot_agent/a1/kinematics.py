"""The robot's model of itself: its own MjModel/MjData, fed with the measured state each tick.

MuJoCo does the kinematics and dynamics (no hand-written leg geometry): foot positions and Jacobians come from
``mj_kinematics``/``mj_comPos``/``mj_jacSite``, the whole-body inertia from the composite rigid-body inertia
(``mj_crb``) and the legs' gravity and Coriolis torques from ``mj_rne``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import mujoco
import numpy as np

from robot_agent.a1.description import LEGS, a1_mjcf


class BodyState(NamedTuple):
    """What the controller knows of the robot in one tick (world frame unless said otherwise)."""

    position: np.ndarray
    """(3,) trunk origin, m"""
    rotation: np.ndarray
    """(3, 3) R, trunk to world"""
    rpy: np.ndarray
    """(3,) roll, pitch, yaw (Z-Y-X), rad"""
    lin_vel: np.ndarray
    """(3,) trunk origin velocity, m/s"""
    ang_vel: np.ndarray
    """(3,) angular velocity, world frame, rad/s"""
    com: np.ndarray
    """(3,) whole-robot centre of mass, m"""
    inertia: np.ndarray
    """(3, 3) whole-robot inertia about the COM, world axes, kg m^2"""
    foot_pos: np.ndarray
    """(4, 3) foot centres, legs FR, FL, RR, RL"""
    foot_vel: np.ndarray
    """(4, 3) absolute foot velocities"""
    leg_jac: np.ndarray
    """(4, 3, 3) d foot_pos / d (abduction, hip, knee) of each leg, world axes"""
    leg_bias: np.ndarray
    """(4, 3) gravity + Coriolis joint torques of each leg (what holds a leg still in the air), N m"""


def _rpy(r: list[float]) -> tuple[float, float, float]:
    """Z-Y-X Euler angles (roll, pitch, yaw) of a rotation matrix given as its nine entries, row by row."""
    return math.atan2(r[7], r[8]), -math.asin(min(max(r[6], -1.0), 1.0)), math.atan2(r[3], r[0])


def rpy_from_rotation(rot: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler angles (roll, pitch, yaw) of a rotation matrix (3, 3). (3,)"""
    return np.array(_rpy(np.asarray(rot, float).reshape(9).tolist()))


class RobotModel:
    """The agent's MuJoCo copy of its robot (compiled from the same MJCF it spawns)."""

    def __init__(self, mjcf: str | None = None) -> None:
        self.model = mujoco.MjModel.from_xml_string(mjcf if mjcf is not None else a1_mjcf())
        self.model.opt.gravity[:] = (0.0, 0.0, -9.81)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.mass_kg = float(m.body_subtreemass[1])
        self._trunk = 1
        sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"foot_{leg}") for leg in LEGS]
        if min(sites) < 0:
            raise ValueError(f"the MJCF needs sites foot_{{{','.join(LEGS)}}} on the feet")
        self._sites = np.array(sites)
        self._jac = np.zeros((12, m.nv))
        """(12, nv): rows 3i .. 3i + 2 are foot i's translational Jacobian d p_i / d qvel"""
        # mj_jacSite writes each foot's (3, nv) rows in place: contiguous views of _jac
        self._jac_rows = [(self._jac[3 * i : 3 * i + 3], site) for i, site in enumerate(sites)]
        leg, row, col = np.ogrid[0:4, 0:3, 0:3]
        self._leg_blocks = (3 * leg + row) * m.nv + 6 + 3 * leg + col
        """(4, 3, 3) flat index of each leg's own block in _jac: its foot's rows, its joints' columns"""
        self._bias = np.zeros(m.nv)
        self.home_q = self.model.qpos0[7:].copy()  # (12,)

    def update(
        self,
        base_position: Sequence[float],
        base_quat: Sequence[float],
        base_lin_vel: Sequence[float],
        base_ang_vel_body: Sequence[float],
        joint_q: Sequence[float],
        joint_dq: Sequence[float],
    ) -> BodyState:
        """Write the measured state into the model and read out the quantities of ``BodyState``.

        base_position (3,), base_quat (4,) (w, x, y, z) body to world, base_lin_vel (3,) world frame,
        base_ang_vel_body (3,) what the gyroscope reads (body frame, also MuJoCo's freejoint angular velocity
        convention), joint_q, joint_dq (12,). Every foot's Jacobian J_i (3, nv) comes from ``mj_jacSite``; the
        feet's velocities are one product J qvel (12,) of the stacked Jacobians.
        """
        m, d = self.model, self.data
        # one conversion each for the whole qpos (19,) and qvel (18,)
        d.qpos[:] = (*base_position, *base_quat, *joint_q)
        d.qvel[:] = (*base_lin_vel, *base_ang_vel_body, *joint_dq)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self._bias)
        for rows, site in self._jac_rows:
            mujoco.mj_jacSite(m, d, rows, None, site)
        # the trunk's rotation as nine floats: its angles and the world angular velocity R omega_b are a few
        # products each, cheaper in plain floats than numpy calls on (3,) and (3, 3)
        r = d.xmat[self._trunk].tolist()
        w_x, w_y, w_z = d.qvel[3:6].tolist()
        # crb: inertia about subtree_com of the root, [Ixx Iyy Izz Ixy Ixz Iyz, m c, m]
        xx, yy, zz, xy, xz, yz = d.crb[self._trunk, :6].tolist()
        omega_world = (r[0] * w_x + r[1] * w_y + r[2] * w_z, r[3] * w_x + r[4] * w_y + r[5] * w_z,
                       r[6] * w_x + r[7] * w_y + r[8] * w_z)  # fmt: skip
        return BodyState(
            position=d.xpos[self._trunk].copy(),
            rotation=np.array(r).reshape(3, 3),
            rpy=np.array(_rpy(r)),
            lin_vel=d.qvel[:3].copy(),
            ang_vel=np.array(omega_world),
            com=d.subtree_com[self._trunk].copy(),
            inertia=np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]),
            foot_pos=d.site_xpos[self._sites],
            foot_vel=(self._jac @ d.qvel).reshape(4, 3),
            leg_jac=self._jac.take(self._leg_blocks),
            leg_bias=self._bias[6:].reshape(4, 3).copy(),
        )
