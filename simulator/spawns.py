"""Spawn scheduling: which spawn requests go in at a step, and in what order (pure: no Zenoh, no MuJoCo).

Robots join in id order whatever order their requests came in, so that a run does not depend on which agent
started first: the requests due by a step wait until every robot the scenario schedules by then has asked,
unless two requests race for one id (replicas started with ``--id auto``: one is spawned, the others are
refused at once so they can take the next free robot), or the simulator gave up on one that never asked.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from typing import Generic, TypeVar

from protocol.messages import SpawnRequest

H = TypeVar("H")
"""what answers a request (the node's Zenoh query): carried along, never looked at"""


class SpawnQueue(Generic[H]):
    """The spawn requests waiting for their step, and the robots the scenario still expects.

    ``schedule``: each scenario robot's id and the control step it joins at.
    """

    def __init__(self, schedule: Mapping[str, int]) -> None:
        self._schedule = dict(schedule)
        self._pending: list[tuple[H, SpawnRequest]] = []
        self._given_up: set[str] = set()

    def add(self, handle: H, request: SpawnRequest) -> None:
        self._pending.append((handle, request))

    def due(self, step: int) -> list[tuple[H, SpawnRequest]]:
        """The requests whose ``at_step`` has come, in robot id order; they leave the queue."""
        due = sorted((p for p in self._pending if p[1].at_step <= step), key=lambda p: p[1].robot_id)
        self._pending = [p for p in self._pending if p[1].at_step > step]
        return due

    def expected(self, step: int, joined: Collection[str]) -> list[str]:
        """Robots the scenario schedules by ``step`` that have not ``joined`` (in the world or departed) and
        were not given up on."""
        return [
            robot_id
            for robot_id, at_step in self._schedule.items()
            if at_step <= step and robot_id not in joined and robot_id not in self._given_up
        ]

    def asked(self) -> set[str]:
        """The robot ids of the pending requests."""
        return {request.robot_id for _, request in self._pending}

    def unrequested(self, step: int, joined: Collection[str]) -> list[str]:
        """The robots ``expected`` by ``step`` that have not asked yet."""
        asked = self.asked()
        return [r for r in self.expected(step, joined) if r not in asked]

    def contested(self) -> bool:
        """Whether two pending requests ask for one robot id."""
        asked = [request.robot_id for _, request in self._pending]
        return len(asked) != len(set(asked))

    def may_spawn(self, step: int, joined: Collection[str]) -> bool:
        """Whether the requests due by ``step`` can go in now: every robot scheduled by then has asked, or
        replicas race for an id."""
        return not self.unrequested(step, joined) or self.contested()

    def give_up(self, robot_id: str) -> list[tuple[H, SpawnRequest]]:
        """Stop waiting for ``robot_id`` (it did not ask in time, or its agent went); returns its pending
        requests, which leave the queue: they came from an agent that is gone, and are answered with a
        refusal. A request it makes after this is handled as any other."""
        self._given_up.add(robot_id)
        dropped = [p for p in self._pending if p[1].robot_id == robot_id]
        self._pending = [p for p in self._pending if p[1].robot_id != robot_id]
        return dropped
