"""The A1 as an agent behaviour: the controller's leg commands sent as LowCmd-like motor commands."""

from __future__ import annotations

from functools import cache

from protocol.errors import FieldError
from protocol.messages import ObjectState, RobotAllocation, RobotState, SpawnReply, WorldInfo
from protocol.robot_kind import Kind
from robot_agent.a1.controller import A1Controller, A1Gains, force_limit_n
from robot_agent.a1.description import A1_WIDTH_M, DEFAULT_PARAMS, a1_mjcf, joint_names
from robot_agent.a1.friction import DEFAULT_FRICTION
from robot_agent.a1.kinematics import RobotModel
from robot_agent.a1.leg_control import DampingReference, LegGains
from robot_agent.a1.locomotion import LocomotionParams
from robot_agent.behaviour import Decision, KindFigures, RobotKind


def damping_reference(lockstep: bool) -> DampingReference:
    """Where the legs compensate their joints' damping: at the measured joint velocity in lockstep, where a
    command acts on the state it was decided on (pipelined: one tick later); at the commanded one in real
    time, where it acts a few ticks late and the measured form would topple the robot (docs/a1.md)."""
    return DampingReference.MEASURED if lockstep else DampingReference.COMMANDED


class A1Behaviour:
    def __init__(self, info: WorldInfo, reply: SpawnReply) -> None:
        if tuple(reply.joint_names) != joint_names():
            raise FieldError("joint_names", f"expected the A1's {joint_names()}, got {reply.joint_names}")
        legs = LegGains(damping_at=damping_reference(info.lockstep))
        self.controller = A1Controller(
            info.footprint_about_p, locomotion=LocomotionParams(legs=legs), obstacles=info.obstacles()
        )

    def update(
        self, state: RobotState, obj: ObjectState, allocation: RobotAllocation | None, dt_s: float
    ) -> Decision:
        # the messages' tuples of floats as they are: the controller reads them element by element or copies
        # them into its MuJoCo model's arrays, so an array of each would be one conversion more
        out = self.controller.update(
            state.base_position, state.base_quat, state.base_lin_vel, state.base_ang_vel, state.joint_q,
            state.joint_dq, state.plate_force, obj.pose, obj.velocity, allocation, dt_s, state.foot_force,
        )  # fmt: skip
        c = out.command
        return Decision(
            out.mode, c.q, c.dq, c.kp, c.kd, c.tau, out.in_contact, out.contact_point, out.contact_normal,
            out.force_limit_n, out.fallen, self.controller.contact.press_n,
        )  # fmt: skip


@cache
def a1_figures() -> KindFigures:
    """The A1's figures: its push limit is the controller's F_lim at its first belief of the ground's
    friction, its length twice its plate's reach ahead of the trunk centre (beyond its feet)."""
    return KindFigures(
        width_m=A1_WIDTH_M,
        push_limit_n=force_limit_n(A1Gains(), DEFAULT_FRICTION.mu_default, RobotModel().mass_kg),
        standoff_m=0.9,
        length_m=2 * DEFAULT_PARAMS.plate_reach_m,
        tracking_tolerance_m=0.15,
    )


A1_CONTROL_RATE_HZ = 250.0
"""the A1's leg control (stance forces through J^T, swing PD) decides at 250 Hz, its MPC at every other
decision (125 Hz, ``LocomotionParams.mpc_every``); its motors hold each command for the 4 ms between"""

A1 = RobotKind(Kind.A1, a1_mjcf, A1Behaviour, a1_figures, A1_CONTROL_RATE_HZ)
