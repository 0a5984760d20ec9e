"""The simulator process: a thin loop that runs the Simulation and talks to the team over Zenoh.

Lockstep (default): at each control tick it publishes the object state, every robot's state and then the
tick, and waits until every live participant has answered that tick (robots with their command, other
participants with StepDone) or the deadline passes, then steps. In pipelined order (``simulator.lockstep``)
it steps the world with the previous tick's commands while it waits instead, and builds the next tick's
states. Real time (``--realtime``): paced by the wall clock, no barrier, the latest command wins.
"""

from __future__ import annotations

import logging
import queue
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np
import zenoh

from protocol.codec import decode, encode
from protocol.errors import DecodeError, FieldError
from protocol.loop_channel import Alarm, LoopChannel, on_own_robot_key
from protocol.messages import (
    EventKind,
    ObjectState,
    PlanTick,
    ProcessStats,
    RobotCommand,
    SpawnReply,
    SpawnRequest,
    StepDone,
    Working,
    WorldEvent,
    WorldTick,
)
from protocol.scenario import Scenario
from protocol.session import SessionOptions, open_session, reliable_publisher
from protocol.tick_cpu import TickCpu
from protocol.tick_trace import Phase, mark
from protocol.timeouts import JOIN_GRACE_S, MAX_MISSES, MAX_WORKING_S, STARTUP_GRACE_S, TICK_DEADLINE_S
from simulator.barrier import REPORT_RATE_HZ, Barrier, TickDeadline, readmissible, reports_due
from simulator.lockstep import DEFAULT_LOCKSTEP, Lockstep
from simulator.robots import CommandReplayed
from simulator.simulation import Simulation
from simulator.spawns import SpawnQueue
from simulator.startup import Roll, StartupWait
from simulator.touches import CLEAR_S, TouchWatch, obstacle_detail, touch_detail
from simulator.window import RecentSamples

log = logging.getLogger("simulator")


@dataclass(frozen=True, slots=True)
class States:
    """A tick's states, encoded: the object's, and each robot's whose state was built."""

    obj: ObjectState
    object_payload: bytes
    robots: dict[str, bytes]


TICK_TIMES_KEPT = 1000
LATENCIES_KEPT = 100_000
"""command latency (tick published -> command received) is kept for the newest this many commands"""
COMMANDS_KEPT = 4096
"""commands the loop finds waiting at most: many ticks' worth of a large team"""
READMIT_WINDOW_S = 0.1
"""a participant dropped from the barrier comes back by answering a tick at most this old (simulated time)"""
REALTIME_MAX_LAG_S = 0.002
"""real time: how far the world may fall behind the wall clock before the lost time is let go. It does not
sprint through the ticks it missed (the team would see the world run faster than time), it carries on from
now: a starved run's simulated time runs slower than the wall clock, and its real-time factor says so"""


class Inbound(StrEnum):
    """What the Zenoh callbacks queue for the main thread (the commands come through their own ring)."""

    REJECTED = "rejected"
    """a message that did not decode: its reason"""
    STEP_DONE = "step_done"
    WORKING = "working"
    """a participant still computing its answer to a tick: (its word, when it came)"""
    ROBOT_ALIVE = "robot_alive"
    OBSERVER_ALIVE = "observer_alive"
    NODE_ALIVE = "node_alive"


@dataclass(frozen=True, slots=True)
class SimulatorConfig:
    """How the simulator process runs a scenario."""

    realtime: bool = False
    lockstep: Lockstep = DEFAULT_LOCKSTEP
    """the order of a lockstep tick: which command drives its physics (ignored in real time)"""
    deadline_s: float = TICK_DEADLINE_S
    """from the tick, or from the newest word of a participant still working on its answer"""
    max_working_s: float = MAX_WORKING_S
    max_misses: int = MAX_MISSES
    startup_timeout_s: float = STARTUP_GRACE_S
    """how long the start waits for an expected participant that never showed a token, after the start-up
    last moved on (``simulator.startup``)"""
    expect_nodes: tuple[str, ...] = ()
    join_timeout_s: float = JOIN_GRACE_S
    """how long a scheduled join waits for a robot whose agent shows no token"""
    stats_period_s: float = 1.0

    def __post_init__(self) -> None:
        if not 0.001 <= self.deadline_s <= 600:
            raise FieldError("deadline_s", f"must be in [0.001, 600], got {self.deadline_s}")
        if self.max_working_s < self.deadline_s:
            limit = f"must be >= deadline_s ({self.deadline_s}), got {self.max_working_s}"
            raise FieldError("max_working_s", limit)
        if self.max_misses < 1:
            raise FieldError("max_misses", f"must be >= 1, got {self.max_misses}")
        if self.startup_timeout_s < 0 or self.join_timeout_s < 0:
            raise FieldError("startup_timeout_s", "timeouts must be >= 0")
        if not isinstance(self.lockstep, Lockstep):
            choices = [m.value for m in Lockstep]
            raise FieldError("lockstep", f"must be one of {choices}, got {self.lockstep!r}")


class SimulatorNode:
    """Owns the Zenoh session; every callback only decodes and queues, the main thread does the work."""

    def __init__(self, scenario: Scenario, options: SessionOptions, config: SimulatorConfig) -> None:
        self.scenario = scenario
        self.config = config
        self.keys = options.keys
        self.sim = Simulation(scenario)
        self.barrier = Barrier(max_misses=config.max_misses)
        period = self.sim.control_period_s
        self.spawns: SpawnQueue[zenoh.Query] = SpawnQueue(
            {r.id: round(r.join_at_s / period) for r in scenario.robots}
        )
        self.counters: Counter[str] = Counter()
        self.touches = TouchWatch(max(1, round(CLEAR_S / period)))
        self.bumps = TouchWatch(max(1, round(CLEAR_S / period)))
        """what touches an obstacle: the object, or a robot"""
        self.inbox: queue.Queue[tuple[str, Any]] = queue.Queue()
        self.alive_robots: set[str] = set()
        self.alive_nodes: set[str] = set()
        self.alive_observers: set[str] = set()
        self._given_up: list[tuple[str, str]] = []
        """robots not waited for (id, why), not yet announced"""
        self.vanished: set[str] = set()
        """participants whose liveliness token appeared, then went (and has not come back)"""
        self.allocation_step = -1
        self.tick_step = 0
        """the step of the tick being answered (pipelined, the world is one step ahead while it waits)"""
        self._deadline: TickDeadline | None = None
        """the wait for the answers to the tick open now (lockstep)"""
        self._next_states: tuple[tuple[int, int], States] | None = None
        """the states of the next tick, built while the barrier waits: ((step, world version), states)"""
        self._report_every = max(1, round(1.0 / (REPORT_RATE_HZ * period)))
        self._answers_next: dict[str, int] = {}
        """real time: the tick each robot named in its newest command (its state goes out from then on)"""
        self._last_due: dict[str, int] = {}
        """the newest tick each robot was due to answer"""
        self._asked: dict[str, int] = {}
        """the newest tick each robot was asked to report at"""
        self._previous_tick = -1
        """the step of the newest tick put"""
        self._tick_times: dict[int, float] = {}  # step -> wall time its tick was published
        self._latencies_s = RecentSamples(LATENCIES_KEPT)
        self.measures: dict[str, float] = {}
        self._cpu = TickCpu()
        self.on_tick: Callable[[Simulation], None] | None = None
        """called after every control tick (the video recorder)"""
        self._stop = False
        self.session = open_session(options, hub=True)
        k = self.keys
        self._pub_object = reliable_publisher(self.session, k.object_state)
        self._pub_tick = reliable_publisher(self.session, k.tick)
        self._pub_plan = reliable_publisher(self.session, k.plan_tick)
        self._pub_events = reliable_publisher(self.session, k.world_events)
        self._pub_stats = reliable_publisher(self.session, k.stats("simulator"))
        self._pub_robot: dict[str, zenoh.Publisher] = {}
        self._handlers: dict[Inbound, Callable[[Any], None]] = {
            Inbound.REJECTED: self._reject,
            Inbound.STEP_DONE: self._on_step_done_received,
            Inbound.WORKING: self._on_working_received,
            Inbound.ROBOT_ALIVE: self._on_robot_token,
            Inbound.OBSERVER_ALIVE: self._on_observer_token,
            Inbound.NODE_ALIVE: self._on_node_token,
        }
        # the commands, which every tick waits for, are read by the loop itself (protocol.loop_channel); the
        # rest comes through callbacks and the inbox, each waking the loop
        self._commands = LoopChannel(
            self.session,
            k.robot_commands,
            RobotCommand,
            COMMANDS_KEPT,
            self.counters,
            log,
            on_own_robot_key(k, "command"),
        )
        self._alarm = Alarm(self._commands.wake)
        self._declared = [
            self._commands.subscriber,
            self.session.declare_subscriber(k.all_step_done, self._on_step_done),
            self.session.declare_subscriber(k.all_working, self._on_working),
            *(
                self.session.liveliness().declare_subscriber(key, self._on_alive(kind), history=True)
                for key, kind in (
                    (k.all_robots_alive, Inbound.ROBOT_ALIVE),
                    (k.all_nodes_alive, Inbound.NODE_ALIVE),
                    (k.all_observers_alive, Inbound.OBSERVER_ALIVE),
                )
            ),
        ]
        self._spawn_queryable = self.session.declare_queryable(k.spawn)
        self._info_queryable = self.session.declare_queryable(k.world_info)
        self._token = self.session.liveliness().declare_token(k.simulator_alive)

    # --- callbacks (Zenoh threads): decode, count, queue ---------------------------------------------------

    def _queue(self, kind: Inbound, payload: Any) -> None:
        """Queue an input for the main loop and wake it (it may be waiting for commands)."""
        self.inbox.put((kind, payload))
        self._commands.wake()

    def _decode(self, sample: zenoh.Sample, kind: type) -> Any:
        try:
            return decode(sample.payload.to_bytes(), kind)
        except DecodeError as exc:
            self._queue(Inbound.REJECTED, f"{sample.key_expr}: {exc}")
            return None

    def _on_step_done(self, sample: zenoh.Sample) -> None:
        if (msg := self._decode(sample, StepDone)) is not None:
            self._queue(Inbound.STEP_DONE, msg)

    def _on_working(self, sample: zenoh.Sample) -> None:
        if (msg := self._decode(sample, Working)) is not None:
            self._queue(Inbound.WORKING, (msg, time.monotonic()))

    def _on_alive(self, kind: Inbound) -> Callable[[zenoh.Sample], None]:
        """The liveliness callback of one kind of participant: (its id, whether its token appeared)."""

        def on_sample(sample: zenoh.Sample) -> None:
            participant = self.keys.participant_of(str(sample.key_expr))
            self._queue(kind, (participant, sample.kind == zenoh.SampleKind.PUT))

        return on_sample

    # --- main thread ---------------------------------------------------------------------------------------

    def _event(self, kind: EventKind, subject: str = "", detail: str = "") -> None:
        log.info("%s %s %s", kind, subject, detail)
        self._pub_events.put(
            encode(
                WorldEvent(
                    step=self.sim.step,
                    sim_time_s=self.sim.sim_time_s,
                    kind=kind,
                    subject=subject,
                    detail=detail,
                )
            )
        )

    def _reject(self, reason: str) -> None:
        self.counters["rejected_messages"] += 1
        log.warning("rejected: %s", reason)

    def _handle(self, kind: Inbound, payload: Any) -> None:
        self._handlers[kind](payload)

    def _on_command_received(self, payload: RobotCommand, received: float) -> None:
        mark(Phase.COMMAND, payload.step)
        if (published := self._tick_times.get(payload.step)) is not None:
            self._latencies_s.add(received - published)
        if payload.robot_id in self.sim.departed and payload.robot_id not in self.sim.robots:
            # sent before its agent's token went, overtaken by that (a declaration): nothing to apply
            self.counters["commands_after_leave"] += 1
            log.debug("command of step %d from departed robot %s ignored", payload.step, payload.robot_id)
            return
        try:
            self.sim.apply_command(payload)
        except CommandReplayed as exc:
            # a genuine command again: a replay, or (with delays) one overtaken by its successor
            self.counters["replayed_commands"] += 1
            self._reject(f"{payload.robot_id}: {exc}")
            return
        except FieldError as exc:
            self._reject(f"{payload.robot_id}: {exc}")
            return
        if not self.config.realtime:
            if self.barrier.answer(payload.robot_id, payload.step, payload.next_step):
                pass
            elif payload.robot_id not in self.barrier.members and self._readmissible(payload.step):
                self.barrier.admit(payload.robot_id)  # a dropped robot that is answering again
                self.barrier.answer(payload.robot_id, payload.step, payload.next_step)
                self._event(EventKind.ROBOT_JOINED, payload.robot_id, "re-admitted to the barrier")
            elif payload.step < self.tick_step:
                self.counters["late_commands"] += 1
        else:
            robot_id = payload.robot_id
            self._answers_next[robot_id] = max(self._answers_next.get(robot_id, 0), payload.next_step)
            if payload.step < self.tick_step - 1:
                self.counters["late_commands"] += 1

    def _on_step_done_received(self, payload: StepDone) -> None:
        if payload.participant_id not in self.alive_nodes:
            self._reject(f"step_done from {payload.participant_id!r}, which has no liveliness token")
        elif self.barrier.answer(payload.participant_id, payload.step, payload.next_step):
            self.allocation_step = max(self.allocation_step, payload.allocation_step)
        elif payload.participant_id not in self.barrier.members and self._readmissible(payload.step):
            # dropped for missing deadlines, answering again (it was stopped, slow, or cut off)
            self.barrier.admit(payload.participant_id)
            self.barrier.answer(payload.participant_id, payload.step, payload.next_step)
            self.allocation_step = max(self.allocation_step, payload.allocation_step)
            self.counters["readmitted_nodes"] += 1
            log.info("%s re-admitted to the barrier at step %d", payload.participant_id, payload.step)

    def _on_working_received(self, payload: tuple[Working, float]) -> None:
        """A word that a participant is still working on its answer: the tick it names waits on, if it is
        the one open and waits for that participant (one put just before its answer may come after it)."""
        word, received_s = payload
        waited = word.step == self.tick_step and word.participant_id in self.barrier.waiting
        if self._deadline is not None and waited:
            self._deadline.working(received_s)
            self.counters["working_words"] += 1

    def _note_token(self, participant: str, alive: bool) -> None:
        (self.vanished.discard if alive else self.vanished.add)(participant)

    def _on_robot_token(self, payload: tuple[str, bool]) -> None:
        robot_id, alive = payload
        self._note_token(robot_id, alive)
        if alive:
            self.alive_robots.add(robot_id)
        else:
            self.alive_robots.discard(robot_id)
            if robot_id in self.sim.robots:
                self.barrier.drop(robot_id, "liveliness token gone")
                self.sim.remove_robot(robot_id)
                self.touches.forget(robot_id)
                self.bumps.forget(robot_id)
                self._pub_robot.pop(robot_id).undeclare()
                self._event(
                    EventKind.ROBOT_LEFT,
                    robot_id,
                    "its agent's liveliness token disappeared; body removed",
                )

    def _on_observer_token(self, payload: tuple[str, bool]) -> None:
        observer, alive = payload
        self._note_token(observer, alive)
        (self.alive_observers.add if alive else self.alive_observers.discard)(observer)

    def _on_node_token(self, payload: tuple[str, bool]) -> None:
        node, alive = payload
        self._note_token(node, alive)
        if alive:
            self.alive_nodes.add(node)
            self.barrier.admit(node)
        else:
            self.alive_nodes.discard(node)
            self.barrier.drop(node, "liveliness token gone")

    def _readmissible(self, step: int) -> bool:
        return readmissible(step, self.tick_step, round(READMIT_WINDOW_S / self.sim.control_period_s))

    def _drain(self, timeout_s: float) -> None:
        """Handle the commands and other inputs that have come, waiting up to ``timeout_s`` for the first."""
        if not (self._handle_commands(self._commands.poll()) | self._handle_inbox()) and timeout_s > 0:
            self._alarm.set(time.monotonic() + timeout_s)
            self._handle_commands(self._commands.wait())
            self._handle_inbox()
        self._serve_queries()

    def _handle_commands(self, commands: list[RobotCommand]) -> bool:
        received = time.monotonic()
        for command in commands:
            self._on_command_received(command, received)
        return bool(commands)

    def _handle_inbox(self) -> bool:
        handled = False
        while True:
            try:
                self._handle(*self.inbox.get_nowait())
            except queue.Empty:
                return handled
            handled = True

    def _serve_queries(self) -> None:
        while (query := self._info_queryable.try_recv()) is not None:
            query.reply(self.keys.world_info, encode(self.sim.world_info(lockstep=not self.config.realtime)))
        while (query := self._spawn_queryable.try_recv()) is not None:
            payload = query.payload
            try:
                request = decode(payload.to_bytes() if payload is not None else b"", SpawnRequest)
            except DecodeError as exc:
                self._reject(f"spawn request: {exc}")
                query.reply(self.keys.spawn, encode(_refusal("unknown", str(exc), self.sim.step)))
                continue
            self.spawns.add(query, request)

    def _spawn_due(self) -> None:
        """Spawn the requests whose ``at_step`` has come, in a deterministic order (``simulator.spawns``)."""
        for query, request in self.spawns.due(self.sim.step):
            if request.robot_id not in self.alive_robots:
                token = self.keys.robot_alive(request.robot_id)
                reason = f"robot {request.robot_id!r} has no liveliness token (declare {token})"
                self._reject(f"spawn request: {reason}")
                query.reply(self.keys.spawn, encode(_refusal(request.robot_id, reason, self.sim.step)))
                continue
            try:
                reply = self.sim.add_robot(request)
            except FieldError as exc:
                self._reject(f"spawn request {request.robot_id!r}: {exc}")
                query.reply(self.keys.spawn, encode(_refusal(request.robot_id, str(exc), self.sim.step)))
                continue
            self._pub_robot[request.robot_id] = reliable_publisher(
                self.session, self.keys.robot_state(request.robot_id)
            )
            self.barrier.admit(request.robot_id)
            query.reply(self.keys.spawn, encode(reply))
            self._event(
                EventKind.ROBOT_JOINED,
                request.robot_id,
                f"{request.kind} spawned at {list(request.initial_pose)}",
            )

    def _joined(self) -> set[str]:
        """Robots that are in the world or have been and left: not expected to ask again."""
        return set(self.sim.robots) | set(self.sim.departed)

    def _wait_for_team(self) -> None:
        """Wait until every expected participant and initial robot is ready or gone (``simulator.startup``),
        then spawn the initial robots.

        Spawning waits for the expected ones so that a recorder sees every robot join, and for every initial
        robot's request, so that they are spawned in id order, not in the order their requests came: the
        world's body order decides its contacts' order, and so the numbers of the whole run.
        """
        startup = StartupWait(self.config.startup_timeout_s, time.monotonic())
        announced: tuple[str, ...] | None = None
        announced_at = 0.0
        while not self._stop:
            self._drain(0.05)
            roll = self._roll(startup, 0)
            nodes = set(self.config.expect_nodes)
            if self.spawns.contested() and not any(n in nodes for n in (*roll.waiting, *roll.absent)):
                self._spawn_due()  # replicas race for an id: one is spawned, the others take the next robot
                continue
            if roll.go:
                if roll.absent:
                    log.warning(
                        "starting without %s: no liveliness token seen in %.0f s while nothing else changed",
                        ", ".join(roll.absent),
                        startup.quiet_s(time.monotonic()),
                    )
                self._give_up([r for r in roll.absent if r not in nodes], "no liveliness token ever seen")
                self._announce_given_up()
                self._spawn_due()
                return
            pending = (*roll.waiting, *roll.absent)
            now = time.monotonic()
            if pending != announced or now - announced_at >= 5.0:
                announced, announced_at = pending, now
                log.info("waiting for %s to join", ", ".join(pending))

    def _roll(self, startup: StartupWait, step: int) -> Roll:
        """Who of the participants expected by ``step`` is ready, waiting, gone or absent; robots gone are
        given up on at once."""
        robots = self.spawns.expected(step, self._joined())
        asked = self.spawns.asked()
        nodes = [n for n in self.config.expect_nodes if step == 0]
        alive = self.alive_nodes | self.alive_observers | self.alive_robots
        ready = {*(r for r in robots if r in asked), *nodes}
        roll = startup.roll([*nodes, *robots], ready, alive, self.vanished, time.monotonic())
        self._give_up([r for r in roll.gone if r in robots], "its agent's liveliness token vanished")
        return roll

    def _give_up(self, robots: list[str], why: str) -> None:
        """Stop waiting for ``robots`` (scheduled to join now): they are not spawned unless they ask again.
        Said in a world event once the run goes on (``_announce_given_up``), when the recorder is there."""
        for robot_id in robots:
            for query, _ in self.spawns.give_up(robot_id):
                query.reply(self.keys.spawn, encode(_refusal(robot_id, f"given up on: {why}", self.sim.step)))
            detail = f"not waited for: {why} before it was spawned"
            log.warning("%s %s", robot_id, detail)
            self._given_up.append((robot_id, detail))

    def _announce_given_up(self) -> None:
        for robot_id, detail in self._given_up:
            self._event(EventKind.ROBOT_DROPPED, robot_id, detail)
        self._given_up.clear()

    def _plan_tick_due(self, step: int) -> bool:
        """Whether a planner answers tick ``step``: one in the barrier named it, or one that is not in it (it
        joins, or was dropped and comes back by answering); in real time, at 100 Hz."""
        if self.config.realtime:
            return step % self._report_every == 0
        return any(self.barrier.due(node, step) for node in self.alive_nodes)

    def _due(self, robot_id: str, step: int) -> bool:
        """Whether ``robot_id`` answers tick ``step`` (so its state goes out): the tick its newest answer
        named has come (a robot that has not answered yet, or was dropped, at every tick)."""
        if self.config.realtime:
            return self._answers_next.get(robot_id, 0) <= step
        return self.barrier.due(robot_id, step)

    def _plan_tick(self, tick: WorldTick, obj: ObjectState) -> PlanTick:
        """``tick`` for the planners, with the object's state ``obj`` and who reported at the last tick each
        answered before it (and was asked to), among the robots the tick lists."""
        reported = tuple(r for r in tick.robots if (a := self._asked.get(r)) is not None
                         and a == self._last_due.get(r) and a < tick.step)  # fmt: skip
        return PlanTick(step=tick.step, sim_time_s=tick.sim_time_s, allocation_step=tick.allocation_step,
                        robots=tick.robots, reported=reported,
                        report_steps=tuple(self._asked[r] for r in reported), pose=obj.pose,
                        velocity=obj.velocity)  # fmt: skip

    def _encoded_states(self, robots: list[str]) -> States:
        """The object's state now and the states of ``robots``, encoded."""
        obj = self.sim.object_state()
        states = self.sim.robot_states(robots)
        return States(obj, encode(obj), {state.robot_id: encode(state) for state in states})

    def _states_of_now(self, robots: list[str]) -> States:
        """This tick's states of ``robots``: the ones built while the last barrier waited, unless the world
        has changed since (a robot spawned or left, a load dropped: its bodies, and so its contacts, are new)
        or a robot due now was not foreseen."""
        now = (self.sim.step, self.sim.world_version)
        built, self._next_states = self._next_states, None
        if built is not None and built[0] == now and all(r in built[1].robots for r in robots):
            return built[1]
        return self._encoded_states(robots)

    def _reporting(self, step: int, due: list[str]) -> tuple[str, ...]:
        """The robots of ``due`` asked to report at ``step`` (``simulator.barrier.reports_due``)."""
        if self.config.realtime:
            return tuple(due)
        planners = self.barrier.answers_after(step, self.sim.robots)
        every = self._report_every
        return tuple(r for r in due if reports_due(step, self.barrier.next_answer(r, step), every, planners))

    def _publish_states(self) -> None:
        """The object's state, the tick and the state of each robot due to answer it, then the plan tick: all
        built first, then put in one burst, so that they leave in one batch and no receiver is woken while the
        rest is still being built. A tick nobody answers and nobody samples puts nothing."""
        self.tick_step = step = self.sim.step
        due = [r for r in self.sim.robots if self._due(r, step)]
        plan_due = self._plan_tick_due(step)
        if not due and not plan_due and step % self._report_every:
            return
        states = self._states_of_now(due)
        # a robot that missed the last deadline may not have reported it: nobody must wait for that report
        in_time = self.barrier.in_time()
        in_barrier = tuple(sorted(r for r in self.sim.robots if r in in_time))
        reporting = self._reporting(step, due)
        tick = WorldTick(step=step, previous_step=self._previous_tick, sim_time_s=self.sim.sim_time_s,
                         allocation_step=self.allocation_step, robots=in_barrier,
                         reporting=reporting)  # fmt: skip
        self._previous_tick = step
        outgoing = [(self._pub_object, states.object_payload), (self._pub_tick, encode(tick))]
        outgoing += [(self._pub_robot[r], states.robots[r]) for r in due]
        if plan_due:
            outgoing.append((self._pub_plan, encode(self._plan_tick(tick, states.obj))))
        self._last_due.update(dict.fromkeys(due, step))
        self._asked.update(dict.fromkeys(reporting, step))
        self._tick_times[tick.step] = time.monotonic()
        self._tick_times.pop(tick.step - TICK_TIMES_KEPT, None)
        for publisher, payload in outgoing:
            publisher.put(payload)
        self.counters["ticks_put"] += 1

    def _advance(self) -> None:
        """One control tick of physics with the commands held now, then whatever follows it."""
        for load in self.sim.advance():
            self._event(EventKind.LOAD_DROPPED, load.name, load.describe())
        touching = self.sim.body_touches()
        for robot in self.touches.update(self.sim.step, touching):
            self._event(EventKind.ROBOT_TOUCHED, robot, touch_detail(touching[robot]))
        bumping = self.sim.obstacle_touches()
        for who in self.bumps.update(self.sim.step, bumping):
            index = bumping[who]
            self._event(
                EventKind.OBSTACLE_TOUCHED, who, obstacle_detail(index, self.scenario.obstacles[index])
            )
        if self.on_tick is not None:
            self.on_tick(self.sim)

    def _lockstep_tick(self) -> None:
        """Answers to the tick just published, and the step it orders (``simulator.lockstep``)."""
        self.barrier.open(self.tick_step)
        if self.config.lockstep.steps_before_barrier:
            # the previous tick's commands drive this step while the robots decide; this tick's arrive only
            # in the barrier's wait below, after it
            self._advance()
            step = self.sim.step  # the states of the robots due next, as far as their last answers tell
            answers = {r: self.barrier.next_answer(r, step - 1) for r in self.sim.robots}
            foreseen = [r for r, n in answers.items() if n is None or n <= step]
            self._next_states = ((step, self.sim.world_version), self._encoded_states(foreseen))
            self._wait_barrier()
        else:
            self._wait_barrier()
            self._advance()

    def _wait_barrier(self) -> None:
        step = self.tick_step
        self._deadline = TickDeadline(time.monotonic(), self.config.deadline_s, self.config.max_working_s)
        while not self.barrier.complete and not self._stop:
            remaining = self._deadline.ends_s - time.monotonic()
            if remaining <= 0:
                missed, dropped = self.barrier.expire()
                for participant in missed:
                    self._event(
                        EventKind.DEADLINE_MISSED,
                        participant,
                        f"no answer to step {step} within {self.config.deadline_s} s",
                    )
                for participant in dropped:
                    detail = self.barrier.dropped[participant]
                    if participant in self.sim.robots:
                        self.sim.damp_robot(participant)
                        detail += "; its motors are in damping mode until it answers again"
                    self._event(EventKind.ROBOT_DROPPED, participant, detail)
                return
            self._drain(min(remaining, 0.05))

    def _wait_scheduled_joins(self) -> None:
        """Wait for the request of every robot the scenario schedules by this step (spawned next, in id
        order, whatever order the requests came in): as the start does (``simulator.startup``), with the
        join timeout as the grace of a robot whose agent shows no token."""
        if self.spawns.may_spawn(self.sim.step, self._joined()):
            return
        startup = StartupWait(self.config.join_timeout_s, time.monotonic())
        while not self._stop:
            roll = self._roll(startup, self.sim.step)
            if self.spawns.may_spawn(self.sim.step, self._joined()):
                self._announce_given_up()
                return  # every one asked (or was given up on), or replicas race for an id
            if roll.go:
                break
            self._drain(0.02)
        for robot_id in self.spawns.unrequested(self.sim.step, self._joined()):
            log.warning(
                "robot %s was scheduled to join at step %d but did not ask in time", robot_id, self.sim.step
            )
        self._give_up(self.spawns.unrequested(self.sim.step, self._joined()), "it did not ask in time")
        self._announce_given_up()

    def stats(self) -> ProcessStats:
        values = {
            "missed_deadlines": float(self.barrier.missed_deadlines),
            "rejected_messages": 0.0,
            "late_commands": 0.0,  # reported when none came, so that a reader can tell 0 from unknown
            "working_words": 0.0,
            **({"slipped_ticks": 0.0} if self.config.realtime else {}),
            **{k: float(v) for k, v in self.counters.items()},
            **self.measures,
        }
        self._cpu.add_to(values)
        if len(self._latencies_s):
            latencies = self._latencies_s.values() * 1e3
            values["command_latency_median_ms"] = float(np.median(latencies))
            values["command_latency_p99_ms"] = float(np.percentile(latencies, 99))
        return ProcessStats(
            participant_id="simulator", step=self.sim.step, names=tuple(values), values=tuple(values.values())
        )

    def run(self, duration_s: float) -> ProcessStats:
        """Run the scenario for ``duration_s`` of simulated time; returns the final counters."""
        self._wait_for_team()
        n_steps = round(duration_s / self.sim.control_period_s)
        stats_every = max(1, round(self.config.stats_period_s / self.sim.control_period_s))
        pacing = "realtime" if self.config.realtime else f"{self.config.lockstep} lockstep"
        self._event(EventKind.STARTED, "", f"{pacing}, {n_steps} steps")
        wall_start = pace_start = time.monotonic()
        while self.sim.step < n_steps and not self._stop:
            self._cpu.tick(self.sim.step)
            self._drain(0.0)
            self._wait_scheduled_joins()
            self._spawn_due()
            mark(Phase.PUBLISH, self.sim.step)
            self._publish_states()
            mark(Phase.PUBLISHED, self.sim.step)
            if self.config.realtime:
                target = pace_start + (self.sim.step + 1) * self.sim.control_period_s
                if (behind := time.monotonic() - REALTIME_MAX_LAG_S - target) > 0:
                    pace_start += behind
                    target += behind
                    self.counters["slipped_ticks"] += round(behind / self.sim.control_period_s)
                while (remaining := target - time.monotonic()) > 0:
                    self._drain(remaining)
                self._advance()
            else:
                self._lockstep_tick()
                mark(Phase.STEP, self.tick_step)
            if self.sim.step % stats_every == 0:
                self._pub_stats.put(encode(self.stats()))
        wall = time.monotonic() - wall_start
        self.measures["wall_time_s"] = wall
        self.measures["real_time_factor"] = self.sim.sim_time_s / max(wall, 1e-9)
        self.measures["ticks_per_s"] = self.sim.step / max(wall, 1e-9)
        final = self.stats()
        self._pub_stats.put(encode(final))
        self._event(
            EventKind.RUN_END,
            "",
            f"{self.sim.step} steps, {self.sim.sim_time_s:.3f} s simulated in {wall:.2f} s wall",
        )
        return final

    def stop(self) -> None:
        self._stop = True
        self._commands.wake()

    def close(self) -> None:
        time.sleep(0.2)  # let the run_end event reach everyone before the liveliness token goes
        self._alarm.close()
        for entity in self._declared:
            entity.undeclare()
        self._token.undeclare()
        self.session.close()


def _refusal(robot_id: str, reason: str, step: int) -> SpawnReply:
    return SpawnReply(
        robot_id=robot_id if robot_id else "unknown",
        accepted=False,
        reason=reason,
        step=step,
        command_key="",
        joint_names=(),
        torque_limits=(),
    )
