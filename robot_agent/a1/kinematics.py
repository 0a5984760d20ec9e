"""The robot's model of itself: its own MjModel/MjData, fed with the measured state each tick.

MuJoCo does the kinematics and dynamics (no hand-written leg geometry): foot positions and Jacobians come from
``mj_kinematics``/``mj_comPos``/``mj_jacSite``, the whole-body inertia from the composite rigid-body inertia
(``mj_crb``) and the legs' gravity and Coriolis torques from ``mj_rne``.
"""

from __future__ import annotations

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


def rpy_from_rotation(rot: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler angles (roll, pitch, yaw) of a rotation matrix. (3,)"""
    return np.array(
        [
            np.arctan2(rot[2, 1], rot[2, 2]),
            -np.arcsin(min(max(rot[2, 0], -1.0), 1.0)),
            np.arctan2(rot[1, 0], rot[0, 0]),
        ]
    )


class RobotModel:
    """The agent's MuJoCo copy of its robot (compiled from the same MJCF it spawns)."""

    def __init__(self, mjcf: str | None = None) -> None:
        self.model = mujoco.MjModel.from_xml_string(mjcf if mjcf is not None else a1_mjcf())
        self.model.opt.gravity[:] = (0.0, 0.0, -9.81)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.mass_kg = float(m.body_subtreemass[1])
        self._trunk = 1
        self._sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"foot_{leg}") for leg in LEGS]
        if min(self._sites) < 0:
            raise ValueError(f"the MJCF needs sites foot_{{{','.join(LEGS)}}} on the feet")
        self._jacp = np.zeros((3, m.nv))
        self._bias = np.zeros(m.nv)
        self.home_q = self.model.qpos0[7:].copy()  # (12,)

    def update(
        self,
        base_position: np.ndarray,
        base_quat: np.ndarray,
        base_lin_vel: np.ndarray,
        base_ang_vel_body: np.ndarray,
        joint_q: np.ndarray,
        joint_dq: np.ndarray,
    ) -> BodyState:
        """Write the measured state into the model and read out the quantities of ``BodyState``.

        base_quat (w, x, y, z) body to world; base_lin_vel world frame; base_ang_vel_body what the gyroscope
        reads (body frame), which is also MuJoCo's freejoint angular velocity convention.
        """
        m, d = self.model, self.data
        d.qpos[:3], d.qpos[3:7], d.qpos[7:] = base_position, base_quat, joint_q
        d.qvel[:3], d.qvel[3:6], d.qvel[6:] = base_lin_vel, base_ang_vel_body, joint_dq
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self._bias)
        rot = d.xmat[self._trunk].reshape(3, 3).copy()
        foot_pos = np.empty((4, 3))
        foot_vel = np.empty((4, 3))
        leg_jac = np.empty((4, 3, 3))
        for i, site in enumerate(self._sites):
            mujoco.mj_jacSite(m, d, self._jacp, None, site)
            foot_pos[i] = d.site_xpos[site]
            foot_vel[i] = self._jacp @ d.qvel
            leg_jac[i] = self._jacp[:, 6 + 3 * i : 9 + 3 * i]
        crb = d.crb[self._trunk]  # inertia about subtree_com of the root: [Ixx Iyy Izz Ixy Ixz Iyz, m c, m]
        inertia = np.array(
            [[crb[0], crb[3], crb[4]], [crb[3], crb[1], crb[5]], [crb[4], crb[5], crb[2]]]
        )  # (3, 3)
        return BodyState(
            position=d.xpos[self._trunk].copy(),
            rotation=rot,
            rpy=rpy_from_rotation(rot),
            lin_vel=np.array(base_lin_vel, float),
            ang_vel=rot @ np.asarray(base_ang_vel_body, float),
            com=d.subtree_com[self._trunk].copy(),
            inertia=inertia,
            foot_pos=foot_pos,
            foot_vel=foot_vel,
            leg_jac=leg_jac,
            leg_bias=self._bias[6:].reshape(4, 3).copy(),
        )
