"""The pusher's MJCF, built with MjSpec: about 12 kg on planar motors (slide x, slide y, hinge yaw).

Its drive force limit matches what an A1-class quadruped can push with its feet's friction (about 40 N).
The body floats at a fixed height on its planar joints and never touches the ground (collision bit 2 only);
the push plate in front is frictionless against the object (priority 2, friction 0, condim 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from protocol.errors import FieldError


@dataclass(frozen=True, slots=True)
class PusherParams:
    """Physical parameters of the pusher."""

    mass_kg: float = 12.0
    half_length_m: float = 0.25
    half_width_m: float = 0.09
    half_height_m: float = 0.12
    height_m: float = 0.2
    """height of the body centre above the ground, m"""
    plate_thickness_m: float = 0.02
    plate_half_width_m: float = 0.08
    plate_half_height_m: float = 0.1
    force_limit_n: float = 40.0
    torque_limit_nm: float = 15.0
    joint_damping: float = 2.0

    def __post_init__(self) -> None:
        for name in (
            "mass_kg",
            "half_length_m",
            "half_width_m",
            "half_height_m",
            "height_m",
            "plate_thickness_m",
            "plate_half_width_m",
            "plate_half_height_m",
            "force_limit_n",
            "torque_limit_nm",
        ):
            if not getattr(self, name) > 0:
                raise FieldError(name, f"must be > 0, got {getattr(self, name)}")

    @property
    def plate_reach_m(self) -> float:
        """distance from the body centre to the plate's front surface, m"""
        return self.half_length_m + self.plate_thickness_m


DEFAULT_PARAMS = PusherParams()
JOINTS = ("x", "y", "yaw")


def pusher_spec(params: PusherParams = DEFAULT_PARAMS) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = "pusher"
    base = spec.worldbody.add_body(name="base", pos=[0, 0, params.height_m])
    for name, kind, axis in (
        ("x", mujoco.mjtJoint.mjJNT_SLIDE, [1, 0, 0]),
        ("y", mujoco.mjtJoint.mjJNT_SLIDE, [0, 1, 0]),
        ("yaw", mujoco.mjtJoint.mjJNT_HINGE, [0, 0, 1]),
    ):
        base.add_joint(name=name, type=kind, axis=axis, damping=params.joint_damping)
    base.add_geom(
        name="chassis",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[params.half_length_m, params.half_width_m, params.half_height_m],
        mass=params.mass_kg,
        contype=2,
        conaffinity=2,
        rgba=[0.2, 0.3, 0.8, 1],
    )
    plate = base.add_body(name="plate", pos=[params.half_length_m + params.plate_thickness_m / 2, 0, 0])
    plate.add_geom(
        name="push_plate",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[params.plate_thickness_m / 2, params.plate_half_width_m, params.plate_half_height_m],
        mass=0.1,
        contype=2,
        conaffinity=2,
        priority=2,
        condim=1,
        friction=[0, 0, 0],
        rgba=[0.9, 0.9, 0.2, 1],
    )
    for name in JOINTS:
        limit = params.torque_limit_nm if name == "yaw" else params.force_limit_n
        spec.add_actuator(
            name=name,
            target=name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            ctrllimited=True,
            ctrlrange=[-limit, limit],
        )
    return spec


def pusher_mjcf(params: PusherParams = DEFAULT_PARAMS) -> str:
    """The pusher as MJCF text, described at the world origin facing +x (what a spawn request carries)."""
    return pusher_spec(params).to_xml()
