"""The coordinator process: a lockstep participant that runs the planner at 100 Hz of simulated time.

Every control tick it answers the simulator's barrier (StepDone); every ``decimation`` ticks it first plans:
it takes the object's state of that step and the reports (AgentStatus) the robots in the barrier gave at the
previous step, waiting for them so the run stays deterministic, then publishes the allocation and its log.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np
import zenoh

from coordinator.planner import Planner, PlannerConfig, RobotReport
from protocol.codec import decode, encode
from protocol.errors import DecodeError, FieldError
from protocol.messages import (
    AgentStatus,
    ObjectState,
    ProcessStats,
    StepDone,
    WorldEvent,
    WorldInfo,
    WorldTick,
)
from protocol.scenario import Task
from protocol.session import SessionOptions, open_session, reliable_publisher, wait_for_world
from protocol.trajectory import Trajectory

log = logging.getLogger("coordinator")

PARTICIPANT_ID = "coordinator"


class CoordinatorExit(Exception):
    """The coordinator cannot go on; the message says why."""


@dataclass(frozen=True, slots=True)
class CoordinatorConfig:
    """How the coordinator process runs."""

    rate_hz: float = 100.0
    wait_timeout_s: float = 60.0
    report_timeout_s: float = 10.0
    """how long to wait for a report the tick promises; long, so that load never changes a lockstep run"""

    def __post_init__(self) -> None:
        if not 1.0 <= self.rate_hz <= 500.0:
            raise FieldError("rate_hz", f"must be in [1, 500], got {self.rate_hz}")


class CoordinatorNode:
    def __init__(
        self, task: Task, planner_config: PlannerConfig, options: SessionOptions, config: CoordinatorConfig
    ) -> None:
        self.task = task
        self.planner_config = planner_config
        self.config = config
        self.keys = options.keys
        self.counters: Counter[str] = Counter()
        self._ticks: queue.Queue[WorldTick | None] = queue.Queue()
        self._cond = threading.Condition()
        self._object: dict[int, ObjectState] = {}
        self._reports: dict[str, dict[int, AgentStatus]] = {}
        self._end: str | None = None
        self._simulator_alive = False
        self._stop = False
        self.session = open_session(options)
        k = self.keys
        self._pub_allocation = reliable_publisher(self.session, k.allocation)
        self._pub_log = reliable_publisher(self.session, k.coordinator_log)
        self._pub_done = reliable_publisher(self.session, k.step_done(PARTICIPANT_ID))
        self._pub_stats = reliable_publisher(self.session, k.stats(PARTICIPANT_ID))
        self._declared = [
            self.session.declare_subscriber(k.tick, self._on_tick),
            self.session.declare_subscriber(k.object_state, self._on_object),
            self.session.declare_subscriber(k.agent_statuses, self._on_status),
            self.session.declare_subscriber(k.world_events, self._on_event),
            self.session.liveliness().declare_subscriber(k.simulator_alive, self._on_simulator, history=True),
        ]
        self._token: Any = None

    def _decode(self, sample: zenoh.Sample, kind: type) -> Any:
        try:
            return decode(sample.payload.to_bytes(), kind)
        except DecodeError as exc:
            self.counters["rejected_messages"] += 1
            log.warning("rejected message on %s: %s", sample.key_expr, exc)
            return None

    def _on_tick(self, sample: zenoh.Sample) -> None:
        if (tick := self._decode(sample, WorldTick)) is not None:
            self._ticks.put(tick)

    def _on_object(self, sample: zenoh.Sample) -> None:
        if (msg := self._decode(sample, ObjectState)) is not None:
            with self._cond:
                self._object[msg.step] = msg
                self._cond.notify_all()

    def _on_status(self, sample: zenoh.Sample) -> None:
        msg = self._decode(sample, AgentStatus)
        if msg is None:
            return
        if msg.robot_id != self.keys.participant_of(str(sample.key_expr)):
            self.counters["rejected_messages"] += 1
            log.warning("rejected status for %r on %s", msg.robot_id, sample.key_expr)
            return
        with self._cond:
            self._reports.setdefault(msg.robot_id, {})[msg.step] = msg
            self._cond.notify_all()

    def _on_event(self, sample: zenoh.Sample) -> None:
        if (msg := self._decode(sample, WorldEvent)) is not None and msg.kind == "run_end":
            self._end = msg.detail
            self._ticks.put(None)

    def _on_simulator(self, sample: zenoh.Sample) -> None:
        self._simulator_alive = sample.kind == zenoh.SampleKind.PUT
        if not self._simulator_alive:
            time.sleep(0.5)  # a clean end announces itself with run_end first
            self._ticks.put(None)

    def _world_info(self) -> WorldInfo:
        info = wait_for_world(self.session, self.keys, self.config.wait_timeout_s, lambda: self._stop)
        if info is None and self._stop:
            raise CoordinatorExit("stopped while waiting for the simulator")
        if info is None:
            raise CoordinatorExit(
                f"no simulator answered on {self.keys.world_info} within {self.config.wait_timeout_s} s"
            )
        return info

    def _wait_inputs(
        self, step: int, robots: tuple[str, ...]
    ) -> tuple[ObjectState | None, list[RobotReport]]:
        """The object's state of ``step`` and each robot's report of ``step - 1`` (missing on timeout)."""
        wanted = step - 1

        def ready() -> bool:
            return step in self._object and all(wanted in self._reports.get(r, {}) for r in robots)

        with self._cond:
            if not self._cond.wait_for(ready, timeout=self.config.report_timeout_s):
                missing = [r for r in robots if wanted not in self._reports.get(r, {})]
                self.counters["missing_reports"] += len(missing)
                log.warning("step %d: no report of step %d from %s", step, wanted, missing)
            obj = self._object.get(step)
            reports = []
            for robot_id in robots:
                status = self._reports.get(robot_id, {}).get(wanted)
                if status is not None:
                    reports.append(
                        RobotReport(
                            robot_id,
                            status.face,
                            status.nominal_offset_m,
                            status.in_contact and status.mode == "push",
                            (status.contact_point[0], status.contact_point[1]),
                        )
                    )
            # what is older than this step is never needed again
            self._object = {s: o for s, o in self._object.items() if s > step}
            for history in self._reports.values():
                for s in [s for s in history if s < wanted]:
                    del history[s]
        return obj, reports

    def run(self) -> None:
        info = self._world_info()
        decimation = max(1, round(1.0 / (self.config.rate_hz * info.control_period_s)))
        dt_s = decimation * info.control_period_s
        planner = Planner(
            self.planner_config, info.footprint_about_p, Trajectory.from_spec(self.task.trajectory)
        )
        log.info(
            "planning every %d ticks (%.0f Hz): controller %s, allocator %s",
            decimation,
            1 / dt_s,
            self.planner_config.controller,
            self.planner_config.allocator,
        )
        self._token = self.session.liveliness().declare_token(self.keys.node_alive(PARTICIPANT_ID))
        allocation_step = -1
        previous_robots: tuple[str, ...] = ()
        while not self._stop:
            tick = self._ticks.get()
            if self._end is not None:
                log.info("run ended: %s", self._end)
                return
            if tick is None:
                if not self._simulator_alive:
                    raise CoordinatorExit("the simulator went away without ending the run")
                continue
            if tick.step % decimation == 0:
                reporting = tuple(r for r in tick.robots if r in previous_robots)
                obj, reports = self._wait_inputs(tick.step, reporting)
                if obj is None:
                    self.counters["missing_object_states"] += 1
                    log.warning("step %d: no object state; skipping this plan", tick.step)
                else:
                    plan = planner.plan(
                        tick.step, obj.sim_time_s, np.array(obj.pose), np.array(obj.velocity), reports, dt_s
                    )
                    for warning in plan.warnings:
                        self.counters["rejected_reports"] += 1
                        log.warning("step %d: %s", tick.step, warning)
                    self._pub_allocation.put(encode(plan.allocation))
                    self._pub_log.put(encode(plan.log))
                    allocation_step = tick.step
            previous_robots = tick.robots
            self._pub_done.put(
                encode(
                    StepDone(participant_id=PARTICIPANT_ID, step=tick.step, allocation_step=allocation_step)
                )
            )

    def stats(self) -> ProcessStats:
        names = ("rejected_messages", "missing_reports", "missing_object_states", "rejected_reports")
        return ProcessStats(
            participant_id=PARTICIPANT_ID,
            step=0,
            names=names,
            values=tuple(float(self.counters[n]) for n in names),
        )

    def stop(self) -> None:
        self._stop = True
        self._ticks.put(None)

    def close(self) -> None:
        try:
            self._pub_stats.put(encode(self.stats()))
            for entity in self._declared:
                entity.undeclare()
            if self._token is not None:
                self._token.undeclare()
        finally:
            self.session.close()
