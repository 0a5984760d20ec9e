"""The A1's MJCF, built with MjSpec from the Menagerie column of ``shared/reference/unitree_a1.md``.

Frames and conventions:
- the trunk is the root body (a freejoint), described at the world origin facing +x at the home height;
- legs in Unitree's order FR, FL, RR, RL, each with abduction (x axis), hip (y) and knee (y) hinges;
- each thigh and calf body is described already rotated into the home pose (hip 0.9, knee -1.8 rad) and its
  joint's ``ref`` is that angle, so ``qpos0`` is the home pose in Unitree's joint convention and the robot
  spawns standing (the simulator only sets the freejoint on spawn);
- every body has an explicit inertial from the table, geoms carry no mass; the calf's inertia is not in the
  table and is derived from a 0.166 kg, 0.2 m rod plus the 0.06 kg foot, about the table's calf COM;
- collision bits 3 on every geom (the terrain uses bit 1, objects 1|2), so feet and, after a fall, the body
  touch the ground and the plate touches objects; sibling legs never overlap at the home pose;
- the push plate (geoms ``push_plate*``) is frictionless against the object (priority 2, friction 0, condim 1)
  and sits far enough ahead of the front feet that they never kick the object while it pushes.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from protocol.errors import FieldError

LEGS = ("FR", "FL", "RR", "RL")
JOINTS_PER_LEG = ("abduction", "hip", "knee")
ROBOT_BITS = 3


@dataclass(frozen=True, slots=True)
class A1Params:
    """Physical parameters of the A1 (Menagerie column of the table; kg, m, kg m^2)."""

    trunk_mass_kg: float = 4.713
    trunk_com_m: tuple[float, float, float] = (0.0, 0.0041, -0.0005)
    trunk_inertia: tuple[float, ...] = (0.0158533, 0.0377999, 0.0456542, -3.66e-5, -6.11e-5, -2.75e-5)
    """xx, yy, zz, xy, xz, yz about the trunk COM, trunk frame"""
    trunk_half_size_m: tuple[float, float, float] = (0.1335, 0.097, 0.057)
    hip_offset_m: tuple[float, float] = (0.183, 0.047)
    """(x, y) of the front-left abduction joint in the trunk frame; the others mirror it"""
    thigh_offset_m: float = 0.08505
    thigh_length_m: float = 0.2
    calf_length_m: float = 0.2
    hip_mass_kg: float = 0.696
    hip_inertia: tuple[float, float, float] = (4.6898e-4, 8.0775e-4, 5.5293e-4)
    thigh_mass_kg: float = 1.013
    thigh_com_m: tuple[float, float, float] = (-0.003237, 0.022327, -0.027326)
    """left legs; the right legs mirror y"""
    thigh_inertia: tuple[float, float, float] = (5.557e-3, 5.139e-3, 1.339e-3)
    calf_mass_kg: float = 0.226
    calf_com_m: tuple[float, float, float] = (0.00473, 0.0, -0.132)
    foot_mass_kg: float = 0.06
    """part of calf_mass_kg; used only to derive the calf's inertia"""
    foot_radius_m: float = 0.02
    foot_friction: float = 0.8
    abduction_range_rad: tuple[float, float] = (-0.802851, 0.802851)
    hip_range_rad: tuple[float, float] = (-1.0472, 4.18879)
    knee_range_rad: tuple[float, float] = (-2.69653, -0.916298)
    torque_limit_nm: float = 33.5
    damping: tuple[float, float, float] = (1.0, 2.0, 2.0)
    """abduction, hip, knee, N m s/rad"""
    armature: float = 0.01
    frictionloss_nm: float = 0.2
    home_q_rad: tuple[float, float, float] = (0.0, 0.9, -1.8)
    home_height_m: float = 0.27
    plate_reach_m: float = 0.30
    """distance from the trunk origin to the plate's front surface, m"""
    plate_half_size_m: tuple[float, float, float] = (0.01, 0.12, 0.1)

    def __post_init__(self) -> None:
        for name in (
            "trunk_mass_kg", "thigh_offset_m", "thigh_length_m", "calf_length_m", "hip_mass_kg",
            "thigh_mass_kg", "calf_mass_kg", "foot_radius_m", "torque_limit_nm", "armature", "home_height_m",
            "plate_reach_m",
        ):  # fmt: skip
            if not getattr(self, name) > 0:
                raise FieldError(name, f"must be > 0, got {getattr(self, name)}")
        if not 0 < self.foot_mass_kg < self.calf_mass_kg:
            raise FieldError(
                "foot_mass_kg", f"must be in (0, calf_mass_kg={self.calf_mass_kg}), got {self.foot_mass_kg}"
            )
        if self.plate_reach_m <= self.hip_offset_m[0] + self.foot_radius_m:
            raise FieldError("plate_reach_m", f"must be ahead of the front feet, got {self.plate_reach_m}")
        for name in ("abduction_range_rad", "hip_range_rad", "knee_range_rad"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise FieldError(name, f"must be (low, high) with low < high, got {(lo, hi)}")

    def calf_inertia(self) -> tuple[float, float, float]:
        """Principal inertia of the calf about its COM: a rod of length calf_length_m plus a sphere foot.

        I_xx = I_yy = m_rod (L^2/12 + (L/2 - |c_z|)^2) + m_foot ((L - |c_z|)^2 + 2 r^2 / 5),
        I_zz = 2 m_foot r^2 / 5 + m_rod r_rod^2 / 2 with the rod's radius r_rod = 0.01 m.
        """
        length, c_z = self.calf_length_m, abs(self.calf_com_m[2])
        m_rod, m_foot, r = self.calf_mass_kg - self.foot_mass_kg, self.foot_mass_kg, self.foot_radius_m
        sphere = 0.4 * m_foot * r**2
        bend = m_rod * (length**2 / 12 + (length / 2 - c_z) ** 2) + m_foot * (length - c_z) ** 2 + sphere
        return (bend, bend, sphere + 0.5 * m_rod * 0.01**2)


DEFAULT_PARAMS = A1Params()

A1_WIDTH_M = 0.30
"""the A1's trunk with its legs in, across its push direction"""


def joint_names() -> tuple[str, ...]:
    """The 12 joint (and motor) names in the order of states and commands: FR_abduction ... RL_knee."""
    return tuple(f"{leg}_{joint}" for leg in LEGS for joint in JOINTS_PER_LEG)


def _y_quat(angle_rad: float) -> list[float]:
    return [float(np.cos(angle_rad / 2)), 0.0, float(np.sin(angle_rad / 2)), 0.0]


def a1_spec(params: A1Params = DEFAULT_PARAMS) -> mujoco.MjSpec:
    """The A1 as an MjSpec (see the module docstring for its conventions)."""
    p = params
    spec = mujoco.MjSpec()
    spec.modelname = "a1"
    spec.compiler.degree = False  # every angle here (ref, range) is in radians
    geom_kw = {"contype": ROBOT_BITS, "conaffinity": ROBOT_BITS, "mass": 0.0}
    trunk = spec.worldbody.add_body(name="trunk", pos=[0, 0, p.home_height_m])
    trunk.add_freejoint(name="root")
    trunk.explicitinertial = True
    trunk.mass = p.trunk_mass_kg
    trunk.ipos = list(p.trunk_com_m)
    trunk.fullinertia = list(p.trunk_inertia)
    trunk.add_geom(
        name="trunk", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(p.trunk_half_size_m),
        rgba=[0.25, 0.25, 0.3, 1], **geom_kw,
    )  # fmt: skip
    # the plate's boom reaches over the front legs' swing space; only the plate itself touches objects
    plate_x = p.plate_reach_m - p.plate_half_size_m[0]
    trunk.add_geom(
        name="push_plate", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[plate_x, 0, 0],
        size=list(p.plate_half_size_m), priority=2, condim=1, friction=[0, 0, 0], rgba=[0.9, 0.9, 0.2, 1],
        **geom_kw,
    )  # fmt: skip
    boom_half = 0.5 * (plate_x - p.trunk_half_size_m[0])
    trunk.add_geom(
        name="plate_boom", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[p.trunk_half_size_m[0] + boom_half, 0, 0.03],
        size=[boom_half, 0.02, 0.015], rgba=[0.5, 0.5, 0.5, 1], **geom_kw,
    )  # fmt: skip
    trunk.add_site(name="imu", pos=[0, 0, 0])
    ranges = (p.abduction_range_rad, p.hip_range_rad, p.knee_range_rad)
    for leg in LEGS:
        sx = 1.0 if leg[0] == "F" else -1.0
        sy = 1.0 if leg[1] == "L" else -1.0
        hip = trunk.add_body(name=f"{leg}_hip", pos=[sx * p.hip_offset_m[0], sy * p.hip_offset_m[1], 0])
        thigh = hip.add_body(
            name=f"{leg}_thigh", pos=[0, sy * p.thigh_offset_m, 0], quat=_y_quat(p.home_q_rad[1])
        )
        calf = thigh.add_body(
            name=f"{leg}_calf", pos=[0, 0, -p.thigh_length_m], quat=_y_quat(p.home_q_rad[2])
        )
        for body, mass, com, inertia in (
            (hip, p.hip_mass_kg, (0.0, 0.0, 0.0), p.hip_inertia),
            (
                thigh,
                p.thigh_mass_kg,
                (p.thigh_com_m[0], sy * p.thigh_com_m[1], p.thigh_com_m[2]),
                p.thigh_inertia,
            ),
            (calf, p.calf_mass_kg, p.calf_com_m, p.calf_inertia()),
        ):
            body.explicitinertial = True
            body.mass = mass
            body.ipos = list(com)
            body.inertia = list(inertia)
        for body, joint, axis, home, rng, damping in zip(
            (hip, thigh, calf), JOINTS_PER_LEG, ([1, 0, 0], [0, 1, 0], [0, 1, 0]), p.home_q_rad, ranges,
            p.damping, strict=True,
        ):  # fmt: skip
            body.add_joint(
                name=f"{leg}_{joint}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis, ref=home, range=list(rng),
                limited=mujoco.mjtLimited.mjLIMITED_TRUE, damping=damping, armature=p.armature,
                frictionloss=p.frictionloss_nm,
            )  # fmt: skip
        thigh.add_geom(
            name=f"{leg}_thigh", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0, 0, 0, 0, 0, -p.thigh_length_m], size=[0.02, 0, 0], rgba=[0.6, 0.6, 0.65, 1], **geom_kw,
        )  # fmt: skip
        # the calf capsule stops short of the foot so the foot sphere alone touches the ground
        calf.add_geom(
            name=f"{leg}_calf", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0, 0, -0.03, 0, 0, -p.calf_length_m + 0.04], size=[0.012, 0, 0], rgba=[0.6, 0.6, 0.65, 1],
            **geom_kw,
        )  # fmt: skip
        calf.add_geom(
            name=f"foot_{leg}", type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=[0, 0, -p.calf_length_m],
            size=[p.foot_radius_m, 0, 0], friction=[p.foot_friction, 0.02, 0.01], rgba=[0.1, 0.1, 0.1, 1],
            **geom_kw,
        )  # fmt: skip
        calf.add_site(name=f"foot_{leg}", pos=[0, 0, -p.calf_length_m])
    for name in joint_names():
        spec.add_actuator(
            name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT, ctrllimited=True,
            ctrlrange=[-p.torque_limit_nm, p.torque_limit_nm],
        )  # fmt: skip
    return spec


def a1_mjcf(params: A1Params = DEFAULT_PARAMS) -> str:
    """The A1 as MJCF text, at the world origin facing +x in its home pose (what a spawn request carries).

    Another robot's MJCF can take its place if it keeps the contract of ``simulator/robots.py`` and the
    names used here (trunk body, ``foot_<leg>`` sites, 12 motors in FR, FL, RR, RL order).
    """
    return a1_spec(params).to_xml()
