"""The coordinator process: a lockstep participant that runs the planner at 100 Hz of simulated time.

Every ``decimation`` control ticks it plans, then answers the simulator's barrier (StepDone), naming the tick
it answers next so that the barrier does not wait for it in between. To plan it takes the object's state of
that step and the reports (AgentStatus) the robots in the barrier gave at the previous step, waiting for them
so the run stays deterministic, then publishes the allocation and its log.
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
from coordinator.reports import ReportBook
from protocol.codec import M, encode
from protocol.errors import FieldError
from protocol.faults import FaultInjector, faulty
from protocol.keys import COORDINATOR_ID
from protocol.messages import (
    AgentStatus,
    EventKind,
    ObjectState,
    ProcessStats,
    StepDone,
    WorldEvent,
    WorldInfo,
    WorldTick,
)
from protocol.scenario import Task
from protocol.session import SessionOptions, decode_sample, open_session, reliable_publisher, wait_for_world
from protocol.trajectory import Trajectory

log = logging.getLogger("coordinator")

PARTICIPANT_ID = COORDINATOR_ID

REPORT_MAX_AGE_S = 0.1
"""a robot whose report of the previous step is missing (lost, or it missed a deadline) is planned for with
its newest report up to this old (simulated time), rather than dropped from the plan for one lost message"""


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
        if not 0.001 <= self.report_timeout_s <= 600.0:
            raise FieldError("report_timeout_s", f"must be in [0.001, 600] s, got {self.report_timeout_s}")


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
        self._book = ReportBook(max_age_steps=0)  # its age bound is set once the control period is known
        self._end: str | None = None
        self._first_object_step: int | None = None
        self._simulator_alive = False
        self._stop = False
        self.session = open_session(options)
        k = self.keys
        self._faults = FaultInjector.from_env()
        self._pub_allocation = faulty(reliable_publisher(self.session, k.allocation), self._faults)
        self._pub_log = faulty(reliable_publisher(self.session, k.coordinator_log), self._faults)
        self._pub_done = faulty(reliable_publisher(self.session, k.step_done(PARTICIPANT_ID)), self._faults)
        self._pub_stats = reliable_publisher(self.session, k.stats(PARTICIPANT_ID))
        self._declared = [
            self.session.declare_subscriber(k.tick, self._on_tick),
            self.session.declare_subscriber(k.object_state, self._on_object),
            self.session.declare_subscriber(k.agent_statuses, self._on_status),
            self.session.declare_subscriber(k.world_events, self._on_event),
            self.session.liveliness().declare_subscriber(k.simulator_alive, self._on_simulator, history=True),
        ]
        self._token: Any = None

    def _decode(self, sample: zenoh.Sample, kind: type[M]) -> M | None:
        return decode_sample(sample, kind, self.counters, log)

    def _on_tick(self, sample: zenoh.Sample) -> None:
        if (tick := self._decode(sample, WorldTick)) is not None:
            self._ticks.put(tick)

    def _on_object(self, sample: zenoh.Sample) -> None:
        if (msg := self._decode(sample, ObjectState)) is not None:
            with self._cond:
                self._object[msg.step] = msg
                if self._first_object_step is None:
                    self._first_object_step = msg.step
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
            self._book.add(msg)
            self._cond.notify_all()

    def _on_event(self, sample: zenoh.Sample) -> None:
        msg = self._decode(sample, WorldEvent)
        if msg is not None and msg.kind == EventKind.ROBOT_LEFT:
            with self._cond:
                self._book.left(msg.subject)
        if msg is not None and msg.kind == EventKind.RUN_END:
            self._end = msg.detail
            self._ticks.put(None)

    def _on_simulator(self, sample: zenoh.Sample) -> None:
        self._simulator_alive = sample.kind == zenoh.SampleKind.PUT
        if not self._simulator_alive:
            time.sleep(0.25)  # a clean end announces itself with run_end first
            self._ticks.put(None)
            with self._cond:  # and stop waiting for inputs that will never come
                self._cond.notify_all()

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
        """The object's state of ``step`` and the reports to plan it with (``coordinator.reports``), after
        waiting at most ``report_timeout_s`` for every robot the tick lists."""
        with self._cond:
            if not self._cond.wait_for(
                lambda: (
                    (step in self._object and self._book.ready(step, robots))
                    or self._stop
                    or not self._simulator_alive
                ),
                self.config.report_timeout_s,
            ):
                missing = self._book.missing(step, robots)
                self.counters["missing_reports"] += len(missing)
                log.warning("step %d: no report of step %d from %s", step, step - 1, list(missing))
            if self._stop or not self._simulator_alive:
                return None, []
            obj = self._object.get(step)
            selection = self._book.select(step, robots)
            self.counters["older_reports_used"] += selection.older_used
            self._object = {s: o for s, o in self._object.items() if s > step}  # never needed again
        return obj, [RobotReport.from_status(status) for status in selection.reports]

    def run(self) -> None:
        info = self._world_info()
        decimation = max(1, round(1.0 / (self.config.rate_hz * info.control_period_s)))
        self._book.max_age_steps = round(REPORT_MAX_AGE_S / info.control_period_s)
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
        answer_from = 0  # the next tick to answer: the first one seen, then only the planning ticks
        previous_robots: tuple[str, ...] = ()
        while not self._stop:
            tick = self._next_tick(backlog=2 * decimation)
            if self._end is not None:
                log.info("run ended: %s", self._end)
                return
            if tick is None:
                if not self._simulator_alive:
                    raise CoordinatorExit("the simulator went away without ending the run")
                continue
            if tick.step % decimation == 0 and self._has_states_of(tick.step):
                reporting = tuple(r for r in tick.robots if r in previous_robots)
                obj, reports = self._wait_inputs(tick.step, reporting)
                if self._stop or not self._simulator_alive:
                    continue  # the next tick is the None that ends the loop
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
                    if plan.held:
                        self.counters["held_allocations"] += 1
                        log.warning("step %d: the QP ended %s; the last allocation is held", tick.step,
                                    plan.log.status)  # fmt: skip
                    self._pub_allocation.put(encode(plan.allocation))
                    self._pub_log.put(encode(plan.log))
                    allocation_step = tick.step
            previous_robots = tick.robots
            with self._cond:
                self._book.listed(tick.step, tick.robots)
            if tick.step >= answer_from:
                # the barrier waits for it only at its planning ticks: between them it has nothing to say
                answer_from = (tick.step // decimation + 1) * decimation
                done = StepDone(participant_id=PARTICIPANT_ID, step=tick.step,
                                allocation_step=allocation_step, next_step=answer_from)  # fmt: skip
                self._pub_done.put(encode(done))

    def _next_tick(self, backlog: int) -> WorldTick | None:
        """The next queued tick, in order (None: woken up to stop).

        Every tick is looked at, in order, because each says which robots report at the next one. In lockstep
        at most ``backlog`` ticks can wait here (the barrier waits for this process at each planning tick);
        more means it was stopped or has just started mid-run: it skips to the newest, whose answer
        re-admits it to the barrier.
        """
        tick = self._ticks.get()
        if self._ticks.qsize() <= backlog:
            return tick
        while tick is not None:
            try:
                newer = self._ticks.get_nowait()
            except queue.Empty:
                break
            if newer is None:
                self._ticks.put(None)  # handled on the next call, after this tick
                break
            tick = newer
        return tick

    def _has_states_of(self, step: int) -> bool:
        """Whether the object's state of ``step`` is sure to come: the object subscription was live by then.

        A coordinator started mid-run gets its first ticks before its other subscriptions take effect; it must
        not wait for states that were published before anyone here listened.
        """
        with self._cond:
            return self._first_object_step is not None and step >= self._first_object_step

    def stats(self) -> ProcessStats:
        names = ("rejected_messages", "missing_reports", "missing_object_states", "rejected_reports",
                 "older_reports_used", "held_allocations")  # fmt: skip
        values = {n: float(self.counters[n]) for n in names}
        if self._faults is not None:
            values.update({n: float(v) for n, v in self._faults.counters.items()})
        return ProcessStats(
            participant_id=PARTICIPANT_ID, step=0, names=tuple(values), values=tuple(values.values())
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
