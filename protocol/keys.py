"""Zenoh key expressions of one team, all under a namespace prefix so teams can share a network."""

from __future__ import annotations

import re
from dataclasses import dataclass

from protocol.errors import FieldError

DEFAULT_NAMESPACE = "quadteam"
COORDINATOR_ID = "coordinator"
"""the coordinator's participant id: its barrier answers, its stats, its liveliness token"""
RECORDER_ID = "recorder"
"""the default observer id of ``quadteam record`` (what the simulator's ``--expect recorder`` waits for)"""
VIEWER_ID = "viewer"
"""the default observer id of ``quadteam view``"""
_NAMESPACE = re.compile(r"[A-Za-z0-9_\-]+(/[A-Za-z0-9_\-]+)*")


@dataclass(frozen=True, slots=True)
class Keys:
    """The key expressions of the team living under ``namespace``."""

    namespace: str = DEFAULT_NAMESPACE

    def __post_init__(self) -> None:
        if not _NAMESPACE.fullmatch(self.namespace):
            raise FieldError(
                "namespace", f"must be chunks of [A-Za-z0-9_-] joined by '/', got {self.namespace!r}"
            )

    def _k(self, *chunks: str) -> str:
        return "/".join((self.namespace, *chunks))

    @property
    def tick(self) -> str:
        return self._k("world", "tick")

    @property
    def world_info(self) -> str:
        """queryable: WorldInfo"""
        return self._k("world", "info")

    @property
    def spawn(self) -> str:
        """queryable: SpawnRequest -> SpawnReply"""
        return self._k("world", "spawn")

    @property
    def plan_tick(self) -> str:
        """the ticks a planner answers (``PlanTick``)"""
        return self._k("world", "plan")

    @property
    def object_state(self) -> str:
        return self._k("object", "state")

    @property
    def allocation(self) -> str:
        return self._k("team", "allocation")

    @property
    def coordinator_log(self) -> str:
        return self._k("team", "coordinator_log")

    @property
    def path_plan(self) -> str:
        """the coordinator's plans of the object's way to its goal (``PathPlan``)"""
        return self._k("team", "path_plan")

    def robot_state(self, robot_id: str) -> str:
        return self._k("robot", robot_id, "state")

    def robot_command(self, robot_id: str) -> str:
        return self._k("robot", robot_id, "cmd")

    def agent_status(self, robot_id: str) -> str:
        return self._k("robot", robot_id, "status")

    @property
    def robot_commands(self) -> str:
        return self._k("robot", "*", "cmd")

    @property
    def agent_statuses(self) -> str:
        return self._k("robot", "*", "status")

    def step_done(self, participant_id: str) -> str:
        return self._k("barrier", participant_id)

    @property
    def all_step_done(self) -> str:
        return self._k("barrier", "*")

    def working(self, participant_id: str) -> str:
        """a participant still computing its answer to a tick (``Working``)"""
        return self._k("barrier", participant_id, "working")

    @property
    def all_working(self) -> str:
        return self._k("barrier", "*", "working")

    def robot_alive(self, robot_id: str) -> str:
        """liveliness token of a robot agent; when it goes, the robot leaves the world"""
        return self._k("alive", "robot", robot_id)

    @property
    def all_robots_alive(self) -> str:
        return self._k("alive", "robot", "*")

    def node_alive(self, participant_id: str) -> str:
        """liveliness token of a lockstep participant that is not a robot (coordinator, test drivers)"""
        return self._k("alive", "node", participant_id)

    @property
    def all_nodes_alive(self) -> str:
        return self._k("alive", "node", "*")

    def observer_alive(self, observer_id: str) -> str:
        """liveliness token of a passive observer (a recorder): waited for at start, never in the barrier"""
        return self._k("alive", "observer", observer_id)

    @property
    def all_observers_alive(self) -> str:
        return self._k("alive", "observer", "*")

    @property
    def simulator_alive(self) -> str:
        return self._k("alive", "simulator")

    @property
    def world_events(self) -> str:
        return self._k("world", "events")

    def stats(self, participant_id: str) -> str:
        return self._k("stats", participant_id)

    @property
    def all_stats(self) -> str:
        return self._k("stats", "*")

    @property
    def everything(self) -> str:
        return self._k("**")

    def participant_of(self, key: str) -> str:
        """The last chunk of an ``alive``, ``barrier`` or ``stats`` key, or the id in ``robot/<id>/...``."""
        chunks = key.split("/")
        prefix = len(self.namespace.split("/"))
        if len(chunks) > prefix + 1 and chunks[prefix] == "robot":
            return chunks[prefix + 1]
        return chunks[-1]
