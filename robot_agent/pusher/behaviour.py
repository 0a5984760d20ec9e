"""The pusher as an agent behaviour: its controller's force output sent as feed-forward motor commands."""

from __future__ import annotations

import numpy as np

from protocol.messages import ObjectState, RobotAllocation, RobotState, SpawnReply, WorldInfo
from protocol.robot_kind import Kind
from robot_agent.behaviour import Decision, KindFigures, RobotKind
from robot_agent.pusher.control import PusherController, PusherGains, push_limit_n
from robot_agent.pusher.description import DEFAULT_PARAMS, pusher_mjcf


class PusherBehaviour:
    def __init__(self, info: WorldInfo, reply: SpawnReply) -> None:
        self.controller = PusherController(info.footprint_about_p, obstacles=info.obstacles())
        self._zeros = np.zeros(len(reply.joint_names))

    def update(
        self, state: RobotState, obj: ObjectState, allocation: RobotAllocation | None, dt_s: float
    ) -> Decision:
        out = self.controller.update(
            np.array(state.joint_q), np.array(state.joint_dq), np.array(state.plate_force),
            np.array(obj.pose), np.array(obj.velocity), allocation, dt_s,
        )  # fmt: skip
        z = self._zeros
        return Decision(
            out.mode, z, z, z, z, out.tau, out.in_contact, out.contact_point, out.contact_normal,
            self.controller.push_limit_n, push_force_n=self.controller.contact.press_n,
        )  # fmt: skip


def pusher_figures() -> KindFigures:
    """The pusher's figures, from its description and its controller's push limit."""
    return KindFigures(
        width_m=2 * DEFAULT_PARAMS.half_width_m,
        push_limit_n=push_limit_n(DEFAULT_PARAMS, PusherGains()),
        standoff_m=0.45,
        length_m=2 * DEFAULT_PARAMS.plate_reach_m,
        tracking_tolerance_m=0.10,
    )


PUSHER_CONTROL_RATE_HZ = 250.0
"""the pusher decides every other tick, as the A1 does: its contact regulation keeps the plate on the face
through the box's jolts (a load dropped, a change of friction) only if it reacts within a few ms; at the
coordinator's 100 Hz, its force held 10 ms at a time, it loses contact about three times as often
(docs/sweeps/pusher.md)"""

PUSHER = RobotKind(Kind.PUSHER, pusher_mjcf, PusherBehaviour, pusher_figures, PUSHER_CONTROL_RATE_HZ)
