"""A kinematic copy of a team's world for MuJoCo's own viewer (``quadteam view --mujoco``).

The scenario's world (:class:`simulator.simulation.Simulation`, never stepped) with each robot attached
from its kind's MJCF when it joins and taken out when it leaves; every frame, :meth:`MujocoMirror.pose`
puts the object at its measured pose and each robot at its measured base pose and joint angles, then runs
the forward kinematics. A join or a departure recompiles the world (``model`` is then a new object: the
viewer must be reopened on it). Loads dropped on the object are not drawn.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import mujoco
import numpy as np

from protocol.messages import EventKind, Message, ObjectState, RobotState, SpawnRequest, WorldEvent
from protocol.scenario import Scenario
from simulator.robots import RobotSlot
from simulator.simulation import Simulation
from simulator.world import OBJECT_BODY


class MujocoMirror:
    """The newest state of a team as a posed MuJoCo model. ``mjcf_by_kind``: robot kind -> MJCF text."""

    def __init__(self, scenario: Scenario, mjcf_by_kind: Mapping[str, str]) -> None:
        self._sim = Simulation(scenario)
        self._scenario = scenario
        self._mjcf_by_kind = dict(mjcf_by_kind)
        self._joint_counts = {
            kind: mujoco.MjModel.from_xml_string(mjcf).nu for kind, mjcf in self._mjcf_by_kind.items()
        }
        self._object: ObjectState | None = None
        self._states: dict[str, RobotState] = {}
        self.unknown_kind = 0

    @property
    def model(self) -> mujoco.MjModel:
        return self._sim.model

    @property
    def data(self) -> mujoco.MjData:
        return self._sim.data

    @property
    def robots(self) -> tuple[str, ...]:
        return tuple(sorted(self._sim.robots))

    def slot(self, robot_id: str) -> RobotSlot:
        """Where ``robot_id``'s bodies and joints are in the current model."""
        return self._sim.robots[robot_id]

    def on_message(self, message: Message) -> None:
        """Keep what the mirror draws; attach or remove robots as they join or leave."""
        if isinstance(message, ObjectState):
            self._object = message
        elif isinstance(message, RobotState):
            if message.robot_id not in self._sim.robots:  # joined before the view started
                kind = next((k for k, n in self._joint_counts.items() if n == len(message.joint_q)), None)
                if kind is None:
                    self.unknown_kind += 1
                    return
                self._attach(message.robot_id, kind)
            self._states[message.robot_id] = message
        elif isinstance(message, WorldEvent):
            if message.kind == EventKind.ROBOT_JOINED and message.subject not in self._sim.robots:
                kind = message.detail.split(" ", 1)[0]
                if kind in self._mjcf_by_kind:
                    self._attach(message.subject, kind)
            # robot_dropped is not a departure: the robot is out of the barrier but its body stays (damped)
            elif message.kind == EventKind.ROBOT_LEFT and message.subject in self._sim.robots:
                self._sim.remove_robot(message.subject)
                self._states.pop(message.subject, None)

    def _attach(self, robot_id: str, kind: str) -> None:
        request = SpawnRequest(
            robot_id=robot_id, kind=kind, mjcf=self._mjcf_by_kind[kind], initial_pose=(0.0, 0.0, 0.0),
            at_step=self._sim.step,
        )  # fmt: skip
        self._sim.add_robot(request)

    def pose(self) -> None:
        """Put the object and every robot at their newest measured poses; forward kinematics."""
        model, data = self._sim.model, self._sim.data
        if self._object is not None:
            obj = self._scenario.object
            x, y, yaw = self._object.pose
            c, s = math.cos(yaw), math.sin(yaw)
            rx, ry = obj.reference_point  # p in the body frame: the box's centre is at -r from p
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
            adr = model.jnt_qposadr[model.body_jntadr[body]]
            data.qpos[adr : adr + 3] = (x - (c * rx - s * ry), y - (s * rx + c * ry), obj.size[2] / 2)
            data.qpos[adr + 3 : adr + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        for robot_id, state in self._states.items():
            slot = self._sim.robots[robot_id]
            if len(state.joint_q) != len(slot.qpos_adr):  # not its kind's joints: counted, not drawn
                self.unknown_kind += 1
                continue
            data.qpos[slot.qpos_adr] = state.joint_q
            if slot.root_free:
                adr = model.jnt_qposadr[model.body_jntadr[slot.root_body]]
                data.qpos[adr : adr + 3] = state.base_position
                data.qpos[adr + 3 : adr + 7] = np.asarray(state.base_quat) / np.linalg.norm(state.base_quat)
        mujoco.mj_kinematics(model, data)
