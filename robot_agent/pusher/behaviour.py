"""The pusher as an agent behaviour: its controller's force output sent as feed-forward motor commands."""

from __future__ import annotations

import numpy as np

from protocol.messages import ObjectState, RobotAllocation, RobotState, SpawnReply, WorldInfo
from robot_agent.behaviour import Decision, RobotKind
from robot_agent.pusher.control import PusherController
from robot_agent.pusher.description import DEFAULT_PARAMS, pusher_mjcf


class PusherBehaviour:
    def __init__(self, info: WorldInfo, reply: SpawnReply) -> None:
        self.controller = PusherController(info.footprint_about_p)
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


PUSHER = RobotKind("pusher", pusher_mjcf, PusherBehaviour, 2 * DEFAULT_PARAMS.half_width_m)
