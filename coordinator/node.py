"""The coordinator process: a participant that runs the planner at 100 Hz of simulated time.

Lockstep (``WorldInfo.lockstep``): every ``decimation`` control ticks it plans, then answers the simulator's
barrier (StepDone), naming the tick it answers next so that the barrier does not wait for it in between. To
plan it takes the object's state of that step and the reports (AgentStatus) the robots in the barrier gave at
the previous step, waiting for them so the run stays deterministic: the previous tick asked for them
(``WorldTick.reports_due``). It publishes the allocation, answers, and only then publishes the plan's log,
which nobody in the run waits for.

Real time: the simulator steps on the wall clock, with no barrier, and a loop that falls behind finds ticks
skipped. The coordinator plans once per ``decimation`` ticks at the newest tick it has, from the newest object
state and each robot's newest report within the age bound, and waits for nothing (``coordinator.reports``).
It counts the reports it planned with that were a planning period or more older than the tick before
(``stale_reports``: the robot's report of this period had not come), the robots it planned without
(``missing_reports``: no report within the age bound) and the planning periods that had no plan
(``skipped_plans``).
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

import numpy as np
import zenoh

from coordinator.planner import Planner, PlannerConfig, RobotReport
from coordinator.reports import RealtimePlans, ReportBook, object_state_is_sure
from protocol.codec import encode
from protocol.errors import FieldError
from protocol.keys import COORDINATOR_ID
from protocol.loop_channel import on_own_robot_key
from protocol.messages import (
    AgentStatus,
    CoordinatorLog,
    EventKind,
    ObjectState,
    StepDone,
    WorldEvent,
    WorldTick,
)
from protocol.participant import Participant, ParticipantExit, TickBacklog
from protocol.scenario import Task
from protocol.session import SessionOptions
from protocol.tick_trace import Phase, mark
from protocol.trajectory import Trajectory

log = logging.getLogger("coordinator")

PARTICIPANT_ID = COORDINATOR_ID

TICKS_KEPT = 64
"""more than the backlog the loop keeps up with (``run``): a loop further behind skips to the newest anyway"""
OBJECT_STATES_KEPT = 64
STATUSES_KEPT = 4096
"""the agents' reports between two plans, for teams far larger than a plan's 5 ticks x a few dozen robots"""

REPORT_MAX_AGE_S = 0.1
"""a robot whose report of the previous step is missing (lost, or it missed a deadline) is planned for with
its newest report up to this old (simulated time), rather than dropped from the plan for one lost message"""


class CoordinatorExit(ParticipantExit):
    """The coordinator cannot go on; the message says why."""


STAT_NAMES = ("rejected_messages", "missing_reports", "missing_object_states", "rejected_reports",
              "older_reports_used", "held_allocations", "stale_reports", "skipped_plans")  # fmt: skip
"""the counters the coordinator's ProcessStats carries"""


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
    """Levels 1 and 2 as a participant: its inputs and loop around ``protocol.participant``'s skeleton."""

    def __init__(
        self, task: Task, planner_config: PlannerConfig, options: SessionOptions, config: CoordinatorConfig
    ) -> None:
        self.task = task
        self.planner_config = planner_config
        self.config = config
        self.keys = k = options.keys
        self._lock = threading.Lock()  # the book: the loop adds reports, an event's thread removes a robot
        self._object: dict[int, ObjectState] = {}
        self._book = ReportBook(max_age_steps=0)  # its age bound is set once the control period is known
        self._pending = TickBacklog()
        self._end: str | None = None
        self._simulator_gone = False
        self._stop = False
        self.node = Participant(PARTICIPANT_ID, options, log, STAT_NAMES, CoordinatorExit)
        self.counters = self.node.counters
        self._pub_allocation = self.node.publisher(k.allocation)
        self._pub_log = self.node.publisher(k.coordinator_log)
        self._pub_done = self.node.publisher(k.step_done(PARTICIPANT_ID))
        # read by the loop itself (protocol.loop_channel.LoopChannel); the object's states are subscribed to
        # before the ticks: a tick that comes promises its successors' object states (coordinator.reports)
        self._objects = self.node.loop_channel(k.object_state, ObjectState, OBJECT_STATES_KEPT)
        self._ticks = self.node.loop_channel(k.tick, WorldTick, TICKS_KEPT)
        self._statuses = self.node.loop_channel(
            k.agent_statuses, AgentStatus, STATUSES_KEPT, on_own_robot_key(k, "status")
        )
        self.node.subscribe(k.world_events, self._on_event)
        self.node.watch_simulator(self._on_simulator_gone)

    def _on_event(self, sample: zenoh.Sample) -> None:
        msg = self.node.decode(sample, WorldEvent)
        if msg is not None and msg.kind == EventKind.ROBOT_LEFT:
            with self._lock:
                self._book.left(msg.subject)
        if msg is not None and msg.kind == EventKind.RUN_END:
            self._end = msg.detail
            self._wake()

    def _on_simulator_gone(self) -> None:
        self._simulator_gone = True
        self._wake()

    def _wake(self) -> None:
        """Wake the loop wherever it waits (its flags are set first: see LoopChannel)."""
        self.node.wake((self._ticks, self._objects, self._statuses))

    def _interrupted(self) -> bool:
        return self._stop or self._end is not None or self._simulator_gone or not self.node.simulator_alive

    def _take_inputs(self, objects: list[ObjectState], statuses: list[AgentStatus]) -> None:
        """Keep ``objects`` and ``statuses``, then what waits in their rings."""
        for obj in (*objects, *self._objects.poll()):
            self._object[obj.step] = obj
        reports = (*statuses, *self._statuses.poll())
        with self._lock:
            for status in reports:
                self._book.add(status)

    def _wait_inputs(
        self, step: int, robots: tuple[str, ...]
    ) -> tuple[ObjectState | None, list[RobotReport]]:
        """The object's state of ``step`` and the reports to plan it with (``coordinator.reports``), after
        waiting at most ``report_timeout_s`` for every robot the tick lists."""
        deadline = time.monotonic() + self.config.report_timeout_s
        objects: list[ObjectState] = []
        statuses: list[AgentStatus] = []
        while True:
            self._take_inputs(objects, statuses)
            with self._lock:
                ready = self._book.ready(step, robots)
            if (step in self._object and ready) or self._interrupted():
                break
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                with self._lock:
                    missing = self._book.missing(step, robots)
                self.counters["missing_reports"] += len(missing)
                log.warning("step %d: no report of step %d from %s", step, step - 1, list(missing))
                break
            if step in self._object:
                objects, statuses = [], self._statuses.wait(remaining)
            else:
                objects, statuses = self._objects.wait(remaining), []
        if self._interrupted():
            return None, []
        obj = self._object.get(step)
        with self._lock:
            selection = self._book.select(step, robots)
        self.counters["older_reports_used"] += selection.older_used
        self._object = {s: o for s, o in self._object.items() if s > step}  # never needed again
        return obj, [RobotReport.from_status(status) for status in selection.reports]

    def run(self) -> None:
        info = self.node.world_info(self.config.wait_timeout_s, lambda: self._stop)
        decimation = max(1, round(1.0 / (self.config.rate_hz * info.control_period_s)))
        self._book.max_age_steps = round(REPORT_MAX_AGE_S / info.control_period_s)
        dt_s = decimation * info.control_period_s
        planner = Planner(
            self.planner_config, info.footprint_about_p, Trajectory.from_spec(self.task.trajectory)
        )
        log.info(
            "planning every %d ticks (%.0f Hz, %s): controller %s, allocator %s",
            decimation,
            1 / dt_s,
            "lockstep" if info.lockstep else "real time",
            self.planner_config.controller,
            self.planner_config.allocator,
        )
        self.node.declare_token(self.keys.node_alive(PARTICIPANT_ID))
        if info.lockstep:
            self._run_lockstep(planner, decimation, dt_s)
        else:
            self._run_realtime(planner, decimation, info.control_period_s)

    def _run_lockstep(self, planner: Planner, decimation: int, dt_s: float) -> None:
        """Plan every ``decimation`` ticks with the inputs each tick names, waiting for them, and answer the
        barrier (module docstring)."""
        allocation_step = -1
        answer_from = 0  # the next tick to answer: the first one seen, then only the planning ticks
        reporting: tuple[str, ...] = ()  # the robots the last tick asked for reports: this one's are sure
        plan_log: CoordinatorLog | None = None
        first_tick_step: int | None = None
        while not self._stop:
            tick = self._next_tick(backlog=2 * decimation)
            if self._end is not None:
                log.info("run ended: %s", self._end)
                return
            if tick is None:
                if not self.node.simulator_alive:
                    raise CoordinatorExit("the simulator went away without ending the run")
                continue
            self.node.cpu.tick()
            if first_tick_step is None:
                first_tick_step = tick.step
            if tick.step % decimation == 0 and object_state_is_sure(tick.step, first_tick_step):
                obj, reports = self._wait_inputs(tick.step, tuple(r for r in tick.robots if r in reporting))
                if self._stop or not self.node.simulator_alive:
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
                    mark(Phase.PLANNED, tick.step)
                    self._pub_allocation.put(encode(plan.allocation))
                    plan_log = plan.log
                    allocation_step = tick.step
            reporting = tick.robots if tick.reports_due else ()
            with self._lock:
                self._book.listed(tick.step, tick.robots)
            if tick.step >= answer_from:
                # the barrier waits for it only at its planning ticks: between them it has nothing to say
                answer_from = (tick.step // decimation + 1) * decimation
                done = StepDone(participant_id=PARTICIPANT_ID, step=tick.step,
                                allocation_step=allocation_step, next_step=answer_from)  # fmt: skip
                self._pub_done.put(encode(done))
                mark(Phase.ANSWERED, tick.step)
            if plan_log is not None:  # after the answer: only the recording reads it, nobody waits for it
                self._pub_log.put(encode(plan_log))
                plan_log = None

    def _run_realtime(self, planner: Planner, decimation: int, control_period_s: float) -> None:
        """Plan once per planning period at the newest tick, from the newest object state and each robot's
        newest report (``coordinator.reports``), waiting for nothing: in real time the simulator steps on the
        wall clock, ticks are skipped, and a plan that waited would only be staler. No barrier to answer."""
        plans = RealtimePlans(decimation)
        while not self._stop:
            ticks = self._newest_ticks()
            if self._end is not None:
                self.counters["skipped_plans"] = plans.skipped
                log.info("run ended: %s", self._end)
                return
            if not ticks:
                if not self.node.simulator_alive and not self._stop:
                    raise CoordinatorExit("the simulator went away without ending the run")
                continue
            tick = ticks[-1]
            self.node.cpu.tick()
            with self._lock:
                self._book.listed(tick.step, tick.robots)
            if not plans.due(tick.step):
                continue
            self._take_inputs([], [])
            obj = self._newest_object(tick.step)
            if obj is None:
                self.counters["missing_object_states"] += 1
                log.warning("step %d: no object state this young; skipping this plan", tick.step)
                continue
            with self._lock:
                selection = self._book.newest(tick.step, tick.robots, stale_after=decimation)
            self.counters["stale_reports"] += selection.older_used
            if selection.missing:
                self.counters["missing_reports"] += len(selection.missing)
                log.debug("step %d: planned without %s (no report this young)", tick.step,
                          list(selection.missing))  # fmt: skip
            reports = [RobotReport.from_status(status) for status in selection.reports]
            dt_s = plans.planned(tick.step) * control_period_s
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
            mark(Phase.PLANNED, tick.step)
            self._pub_allocation.put(encode(plan.allocation))
            self._pub_log.put(encode(plan.log))
        self.counters["skipped_plans"] = plans.skipped

    def _newest_ticks(self) -> list[WorldTick]:
        """Every tick queued now, waiting for one if none is (empty: woken up to stop)."""
        if self._stop or self._end is not None or self._simulator_gone:
            return []
        return self._ticks.wait()

    def _newest_object(self, step: int) -> ObjectState | None:
        """The newest object state of tick ``step`` or before, if at most the report age bound old; it and the
        older ones are forgotten."""
        newest = max((s for s in self._object if s <= step), default=None)
        if newest is None:
            return None
        obj = self._object[newest]
        self._object = {s: o for s, o in self._object.items() if s > newest}
        return obj if step - newest <= self._book.max_age_steps else None

    def _next_tick(self, backlog: int) -> WorldTick | None:
        """The next queued tick, in order (None: woken up to stop).

        Every tick is looked at, in order, because each says which robots report at the next one. In lockstep
        at most ``backlog`` ticks can wait here (the barrier waits for this process at each planning tick);
        more means it was stopped or has just started mid-run: it skips to the newest, whose answer
        re-admits it to the barrier.
        """
        if not self._pending:
            # checked before waiting (a wake-up read along with ticks is not kept); the flags only: the
            # simulator's token may not be seen yet when the loop starts
            if self._stop or self._end is not None or self._simulator_gone:
                return None
            self._pending.add(self._ticks.wait())
        return self._pending.next_in_order(backlog)

    def stop(self) -> None:
        self._stop = True
        self._wake()

    def close(self) -> None:
        self.node.close()
