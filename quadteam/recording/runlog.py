"""A recorded run as time series: what the report's tables and plots are drawn from.

``read_run_log`` decodes a run's ``run.mcap`` once and keeps the messages a report needs: the object's state
at p, the coordinator's decisions and plans, the agents' reports (contact points), the robots' base positions
(for the terrain under their feet) and the world's events.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from protocol.errors import DecodeError
from protocol.messages import (
    AgentMode,
    AgentStatus,
    CoordinatorLog,
    EventKind,
    Message,
    ObjectState,
    PathPlan,
    RobotState,
    WorldEvent,
)
from protocol.scenario import Scenario
from protocol.trajectory import Trajectory
from quadteam.recording.recorder import Record, read_records
from quadteam.report.metrics import TrackingSeries, desired_path, tracking_series

# Robot states come at 500 Hz per robot; the terrain under a robot's feet does not need more than 50 Hz.
ROBOT_STATE_DECIMATION = 10
# Keys whose messages neither the report nor the metrics read (commands, barrier answers, allocations, which
# the coordinator log repeats): skipping them halves the time to read a log.
_UNUSED_CHANNELS = ("cmd", "barrier", "allocation")


@dataclass(frozen=True, slots=True)
class RobotSeries:
    """One robot over time, from the coordinator's logs and the agent's reports."""

    robot_id: str
    alloc_t: np.ndarray
    """times of the coordinator ticks at which the robot was in the team, s"""
    force_n: np.ndarray
    offset_m: np.ndarray
    in_contact: np.ndarray
    contact_t: np.ndarray
    """times of the agent's reports while it pushed in contact, s"""
    contact_points: np.ndarray
    """(n, 2) measured contact points, world frame, m"""
    base_t: np.ndarray
    base_xy: np.ndarray
    """(n, 2) base positions, world frame, m"""


@dataclass(slots=True)
class RunLog:
    """The decoded messages of one run that a report uses."""

    states: list[ObjectState] = field(default_factory=list)
    coordinator: list[CoordinatorLog] = field(default_factory=list)
    statuses: list[AgentStatus] = field(default_factory=list)
    robot_states: list[RobotState] = field(default_factory=list)
    events: list[WorldEvent] = field(default_factory=list)
    plans: list[PathPlan] = field(default_factory=list)
    """the coordinator's plans of the way to a goal, in order"""
    messages: list[Message] = field(default_factory=list)
    """the messages the metrics read, in the log's order (every one but the unused channels and the skipped
    robot states)"""

    def tracking(self, scenario: Scenario) -> TrackingSeries:
        return tracking_series(self.states, self.desired_path(scenario))

    def desired_path(self, scenario: Scenario) -> Trajectory:
        """The trajectory the run tracked (``quadteam.report.metrics.desired_path``)."""
        return desired_path(scenario, self.plans)

    @property
    def controller(self) -> str:
        return self.coordinator[-1].controller if self.coordinator else "none"

    @property
    def allocator(self) -> str:
        return self.coordinator[-1].allocator if self.coordinator else "none"

    @property
    def robot_kinds(self) -> list[str]:
        """The kinds of the robots that joined, in order of first appearance."""
        kinds = [e.detail.split(" ", 1)[0] for e in self.events if e.kind == EventKind.ROBOT_JOINED]
        return list(dict.fromkeys(kinds))

    def robot_ids(self) -> list[str]:
        ids = [e.subject for e in self.events if e.kind == EventKind.ROBOT_JOINED]
        ids += [rid for log in self.coordinator for rid in log.robots]
        return list(dict.fromkeys(ids))

    def robot_series(self, robot_id: str) -> RobotSeries:
        rows = [
            (log.sim_time_s, log.force_n[i], log.offset_m[i], log.in_contact[i])
            for log in self.coordinator
            for i, rid in enumerate(log.robots)
            if rid == robot_id
        ]
        alloc = np.array(rows, dtype=float).reshape(-1, 4)
        step_time = {s.step: s.sim_time_s for s in self.states}
        contacts = [
            (step_time[s.step], *s.contact_point)
            for s in self.statuses
            if s.robot_id == robot_id and s.in_contact and s.mode == AgentMode.PUSH and s.step in step_time
        ]
        contact = np.array(contacts, dtype=float).reshape(-1, 3)
        bases = [
            (s.sim_time_s, s.base_position[0], s.base_position[1])
            for s in self.robot_states
            if s.robot_id == robot_id
        ]
        base = np.array(bases, dtype=float).reshape(-1, 3)
        return RobotSeries(
            robot_id,
            alloc[:, 0],
            alloc[:, 1],
            alloc[:, 2],
            alloc[:, 3] > 0.5,
            contact[:, 0],
            contact[:, 1:],
            base[:, 0],
            base[:, 1:],
        )


def parse_records(records: Iterable[Record]) -> RunLog:
    """The run log of ``records`` (undecodable ones are skipped, as in the metrics)."""
    run = RunLog()
    robot_state_count: dict[str, int] = {}
    for record in records:
        chunks = record.key.split("/")
        if chunks[-1] in _UNUSED_CHANNELS or "barrier" in chunks:
            continue
        if chunks[-1] == "state" and "robot" in chunks:
            n = robot_state_count.get(record.key, 0)
            robot_state_count[record.key] = n + 1
            if n % ROBOT_STATE_DECIMATION:
                continue
        try:
            message = record.message()
        except DecodeError:
            continue
        run.messages.append(message)
        if isinstance(message, ObjectState):
            run.states.append(message)
        elif isinstance(message, CoordinatorLog):
            run.coordinator.append(message)
        elif isinstance(message, AgentStatus):
            run.statuses.append(message)
        elif isinstance(message, WorldEvent):
            run.events.append(message)
        elif isinstance(message, RobotState):
            run.robot_states.append(message)
        elif isinstance(message, PathPlan):
            run.plans.append(message)
    run.states.sort(key=lambda s: s.sim_time_s)
    run.coordinator.sort(key=lambda c: c.sim_time_s)
    return run


def read_run_log(path: Path) -> RunLog:
    """The run log recorded in the MCAP file ``path``."""
    return parse_records(read_records(path))
