"""The robot agent process: one per robot. Spawns its robot, then answers its control ticks with commands.

Start-up: declare the robot's liveliness token, wait for the simulator (``WorldInfo``), subscribe to the
states it needs, then ask to be spawned with its own MJCF. It decides at its kind's control rate
(``RobotKind.control_rate_hz``: the A1 at 250 Hz, every other tick of the 500 Hz clock): each command names
the next tick it answers, the simulator holds the command until then and puts the robot's state only on the
ticks it answers. So the loop waits for its robot's state, reads that tick and the object's state (put just
before it), runs its controller and publishes its command (which answers the tick), then its status when
reports are due or its mode has changed. In lockstep reports are due when the tick lists the robot
(``WorldTick.reporting``). In real time the simulator lists every robot, as it cannot know when a planner
plans; the agent reports at the coordinator's default rate instead (``RealtimeReports``), as every message
costs each process that sends or receives it CPU the team's ticks need.

In lockstep it acts on the tick it has and the allocation the tick names, waiting for them. In real time it
acts on the newest state (older queued ones are skipped and counted) and the newest allocation it has.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import zenoh

from protocol.codec import decode, encode
from protocol.command_mac import CommandKey
from protocol.errors import FieldError
from protocol.geometry import face
from protocol.messages import (
    AgentStatus,
    Allocation,
    EventKind,
    ObjectState,
    RobotState,
    SpawnReply,
    SpawnRequest,
    WorldEvent,
    WorldInfo,
    WorldTick,
)
from protocol.participant import Participant, ParticipantExit
from protocol.schema import UNPLACED
from protocol.session import SessionOptions
from protocol.tick_trace import Phase, mark
from protocol.timeouts import INPUT_TIMEOUT_S, WORLD_WAIT_S
from robot_agent.behaviour import next_decision
from robot_agent.kinds import robot_kind
from robot_agent.safety import AllocationGate, SafetyConfig

log = logging.getLogger("robot_agent")

TICKS_KEPT = 64
"""ticks and object states a loop that fell behind finds waiting"""
STATES_KEPT = 8
"""its robot's states a loop that fell behind finds waiting (it acts on the newest: the older are skipped)"""
MAX_DT_TICKS = 10
"""a loop that skipped ticks (real time, or after a stall) advances its controller by the ticks that passed,
up to this many: a longer gap is a stall, after which its state is stale anyway"""
SPAWN_QUERY_TIMEOUT_S = 7 * 24 * 3600.0
"""how long the spawn query stays open: the agent itself stops waiting when the simulator goes"""


REALTIME_REPORT_RATE_HZ = 100.0
"""how often a real-time agent reports: the coordinator's default planning rate"""


class RealtimeReports:
    """When a real-time agent sends its report: on the first tick it handles of each period of ``every``
    ticks, the periods ending on the tick before each plan of a coordinator planning every ``every`` ticks
    (a plan at tick ``k * every`` then has the report of ``k * every - 1``, as in lockstep). Pure."""

    def __init__(self, every: int) -> None:
        if every < 1:
            raise FieldError("every", f"must be >= 1, got {every}")
        self.every = every
        self._last_period: int | None = None

    @classmethod
    def at_rate(cls, rate_hz: float, control_period_s: float) -> RealtimeReports:
        """Reports at ``rate_hz`` of simulated time (at most one per tick)."""
        return cls(max(1, round(1.0 / (rate_hz * control_period_s))))

    def due(self, step: int) -> bool:
        """Whether the agent reports at tick ``step`` (each tick it handles is asked once, in order)."""
        period = (step + 1) // self.every
        if period == self._last_period:
            return False
        self._last_period = period
        return True


class AgentExit(ParticipantExit):
    """The agent cannot go on; the message says why (shown to the user, exit code 1)."""


class SpawnRefused(AgentExit):
    """The simulator refused to spawn the robot; ``taken``: because another agent's robot has its id."""

    def __init__(self, message: str, taken: bool) -> None:
        super().__init__(message)
        self.taken = taken


STAT_NAMES = ("rejected_messages", "missing_states", "missing_allocations", "skipped_ticks", "safe_ticks",
              "unknown_robot_allocations")  # fmt: skip
"""the counters an agent's ProcessStats carries"""


@dataclass(frozen=True, slots=True)
class AgentConfig:
    """Who this agent is and where its robot starts."""

    robot_id: str
    kind: str = "pusher"
    face: str = "-x"
    """its face; ``UNPLACED``: the coordinator places it (it follows its allocations' face and point)"""
    offset_m: float = 0.0
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    join_at_s: float = 0.0
    leave_at_s: float | None = None
    wait_timeout_s: float = WORLD_WAIT_S
    input_timeout_s: float = INPUT_TIMEOUT_S
    """how long to wait for a state or allocation the tick promises before acting without it"""
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    def __post_init__(self) -> None:
        robot_kind(self.kind)  # validates the name
        if self.face != UNPLACED:
            face((-1, 1, -1, 1), self.face)  # validates the face name
        if not 0.001 <= self.input_timeout_s <= 600:
            raise FieldError("input_timeout_s", f"must be in [0.001, 600] s, got {self.input_timeout_s}")
        if self.join_at_s < 0:
            raise FieldError("join_at_s", f"must be >= 0, got {self.join_at_s}")
        if self.leave_at_s is not None and self.leave_at_s <= self.join_at_s:
            raise FieldError("leave_at_s", f"must be > join_at_s ({self.join_at_s}), got {self.leave_at_s}")


class AgentNode:
    """One robot agent: its own inputs and loop around the participant skeleton (``protocol.participant``)."""

    def __init__(self, config: AgentConfig, options: SessionOptions) -> None:
        self.config = config
        self.keys = k = options.keys
        rid = config.robot_id
        self._cond = threading.Condition()
        self._recent_ticks: dict[int, WorldTick] = {}
        self._recent_objects: dict[int, ObjectState] = {}
        self._allocations: deque[Allocation] = deque(maxlen=16)
        self._end: str | None = None
        self._removed: str | None = None
        self._stop = False
        self._gate: AllocationGate | None = None
        self._robots_seen: set[str] = set()
        self._spawned_at: int | None = None  # the step its robot was spawned at
        self.node = Participant(rid, options, log, STAT_NAMES, AgentExit)
        self.counters = self.node.counters
        self.session = self.node.session
        self.node.declare_token(k.robot_alive(rid))
        self._pub_cmd = self.node.publisher(k.robot_command(rid))
        self._pub_status = self.node.publisher(k.agent_status(rid))
        # what each tick needs, read by the loop itself: see protocol.loop_channel.LoopChannel
        self._ticks = self.node.loop_channel(k.tick, WorldTick, TICKS_KEPT)
        self._states = self.node.loop_channel(k.robot_state(rid), RobotState, STATES_KEPT)
        self._objects = self.node.loop_channel(k.object_state, ObjectState, TICKS_KEPT)
        self.node.subscribe(k.allocation, self._on_allocation)
        self.node.subscribe(k.world_events, self._on_event)
        self.node.watch_simulator(self._wake)
        self.node.watch_liveliness(k.all_nodes_alive, self._on_node_alive)

    # --- callbacks ----------------------------------------------------------------------------------------

    def _on_allocation(self, sample: zenoh.Sample) -> None:
        if (msg := self.node.decode(sample, Allocation)) is not None:
            with self._cond:
                self._allocations.append(msg)
                self._cond.notify_all()
            if (gate := self._gate) is not None:
                gate.seen(msg.step)

    def _on_event(self, sample: zenoh.Sample) -> None:
        msg = self.node.decode(sample, WorldEvent)
        if msg is None:
            return
        if msg.kind == EventKind.RUN_END:
            self._end = msg.detail
        elif msg.kind == EventKind.ROBOT_LEFT and msg.subject == self.config.robot_id:
            self._removed = msg.detail  # e.g. its token lapsed while this process was stopped
        else:
            return
        self._wake()

    def _on_node_alive(self, sample: zenoh.Sample) -> None:
        if self._end is not None:  # after run_end the others leave as they should: nothing to void or warn of
            return
        if sample.kind == zenoh.SampleKind.DELETE and (gate := self._gate) is not None:
            gate.participant_left(self.keys.participant_of(str(sample.key_expr)))
            self._wake()

    def _wake(self) -> None:
        """Wake the loop, wherever it waits: for a tick, a state or an allocation."""
        with self._cond:
            self._cond.notify_all()
        self.node.wake((self._ticks, self._states, self._objects))

    # --- start-up -----------------------------------------------------------------------------------------

    def _spawn(self, info: WorldInfo, mjcf: str) -> SpawnReply:
        request = SpawnRequest(
            robot_id=self.config.robot_id,
            kind=self.config.kind,
            mjcf=mjcf,
            initial_pose=self.config.start,
            at_step=round(self.config.join_at_s / info.control_period_s),
        )
        # The simulator replies at at_step of simulated time, which a slow lockstep run (A1s run at a tenth of
        # real time on a loaded machine), or a start that waits for a slow team, reaches any number of wall
        # seconds later: the simulator answers every request it holds, so wait as long as it is alive.
        replies = self.session.get(self.keys.spawn, payload=encode(request), timeout=SPAWN_QUERY_TIMEOUT_S)
        while not (self._stop or self._end is not None or self.node.simulator_gone):
            try:
                reply = replies.try_recv()
            except zenoh.ZError:  # the query is over: no (more) answers
                break
            if reply is None:
                time.sleep(0.01)
                continue
            if reply.ok is None:
                continue
            answer = decode(reply.ok.payload.to_bytes(), SpawnReply)
            if not answer.accepted:
                why = f"the simulator refused to spawn {self.config.robot_id!r}: {answer.reason}"
                raise SpawnRefused(why, taken="already taken" in answer.reason)
            return answer
        if self._stop:
            raise AgentExit("stopped while waiting to be spawned")
        if self._end is not None:
            raise AgentExit(f"the run ended before {self.config.robot_id!r} was spawned")
        raise AgentExit(f"the simulator went away before it spawned {self.config.robot_id!r}")

    # --- the loop -----------------------------------------------------------------------------------------

    def _newest_state(self) -> RobotState | None:
        """The newest state of the robot queued (older ones are skipped and counted); None when woken up with
        none. The simulator puts it only on the ticks the robot answers, after that tick and the object's
        state, so waiting for it is waiting for the robot's next tick."""
        states = [s for s in self._states.wait() if s.robot_id == self.config.robot_id]
        if not states:
            return None
        state = states[-1]
        # states from before its robot was spawned (an agent started ahead of its join) are not its own
        if (spawned := self._spawned_at) is not None and state.step >= spawned:
            self.counters["skipped_ticks"] += sum(1 for s in states[:-1] if s.step >= spawned)
        return state

    def _inputs_of(self, step: int) -> tuple[WorldTick, ObjectState] | None:
        """The tick and the object's state of ``step``: put just before the robot's state of that step, so
        already in their rings unless a message was lost; then wait up to ``input_timeout_s``. Those of other
        steps are kept a while: in real time the loop may find the next ones before the state they go with."""
        deadline = time.monotonic() + self.config.input_timeout_s
        ticks, objects = self._ticks.poll(), self._objects.poll()
        while True:
            self._recent_ticks.update((t.step, t) for t in ticks)
            self._recent_objects.update((o.step, o) for o in objects)
            tick, obj = self._recent_ticks.get(step), self._recent_objects.get(step)
            found = tick is not None and obj is not None
            # each comes in order from its one publisher: once a newer one is here, this step's was lost (a
            # ring that overflowed while the process was stopped), and waiting for it is pointless
            lost = any(step not in recent and max(recent, default=-1) > step
                       for recent in (self._recent_ticks, self._recent_objects))  # fmt: skip
            if found or lost:
                for recent in (self._recent_ticks, self._recent_objects):
                    for old in [k for k in recent if k <= step]:
                        del recent[old]
                return (tick, obj) if found else None
            remaining = deadline - time.monotonic()
            if self._interrupted() or remaining <= 0:
                return None
            if tick is None:
                ticks, objects = self._ticks.wait(remaining), self._objects.poll()
            else:
                ticks, objects = [], self._objects.wait(remaining)

    def _interrupted(self) -> bool:
        """Whether the loop must stop waiting for an input: the run is over or cannot go on."""
        ended = self._end is not None or self._removed is not None
        return self._stop or ended or not self.node.simulator_alive

    def _allocation_of(self, step: int) -> Allocation | None:
        """The allocation stamped ``step`` (the tick names it), waiting for it; None when step < 0.

        Allocations arrive in order from their one publisher: once a newer one is here, the named one was lost
        and waiting for it is pointless.
        """
        if step < 0:
            return None
        with self._cond:
            found = self._cond.wait_for(
                lambda: any(a.step >= step for a in self._allocations) or self._interrupted(),
                timeout=self.config.input_timeout_s,
            )
            if found and not any(a.step == step for a in self._allocations):
                found = False
            if not found and not self._interrupted():
                self.counters["missing_allocations"] += 1
                log.warning("allocation of step %d did not arrive; using the newest one", step)
            if not found:
                return self._allocations[-1] if self._allocations else None
            return next(a for a in self._allocations if a.step == step)

    def run(self) -> None:
        info = self.node.world_info(self.config.wait_timeout_s, lambda: self._stop)
        log.info("simulator found: control period %.4f s", info.control_period_s)
        kind = robot_kind(self.config.kind)
        reply = self._spawn(info, kind.mjcf())
        log.info(
            "spawned %s at step %d with joints %s", self.config.robot_id, reply.step, list(reply.joint_names)
        )
        self._spawned_at = reply.step
        key = CommandKey.from_hex(reply.command_key)  # kept in memory only: never logged, never sent again
        behaviour = kind.behaviour(info, reply)
        gate = self._gate = AllocationGate(self.config.safety, info.control_period_s)
        reported: tuple[str, bool, bool] | None = None  # what the last status said: mode, fallen, contact
        realtime_reports = RealtimeReports.at_rate(REALTIME_REPORT_RATE_HZ, info.control_period_s)
        every = kind.control_every(info.control_period_s)
        decided_step: int | None = None  # the tick of the last decision
        while not self._stop:
            state = self._newest_state()
            if self._end is not None:
                log.info("run ended: %s", self._end)
                return
            if not self.node.simulator_alive:
                raise AgentExit("the simulator went away without ending the run")
            if self._removed is not None:
                raise AgentExit(f"the simulator removed robot {self.config.robot_id!r}: {self._removed}")
            if state is None or state.step < reply.step:
                continue
            mark(Phase.AGENT_TICK, state.step)
            self.node.cpu.tick(state.step)
            if self.config.leave_at_s is not None and state.sim_time_s >= self.config.leave_at_s - 1e-9:
                log.info("leaving the team at %.3f s as scheduled", state.sim_time_s)
                return
            inputs = self._inputs_of(state.step)
            if inputs is None:
                if self._interrupted():
                    continue  # stopping, or the run is over: not a lost input
                self.counters["missing_states"] += 1
                log.warning("no tick or object state for step %d", state.step)
                continue
            tick, obj = inputs
            self._robots_seen.update(tick.robots)
            if info.lockstep:
                named = tick.allocation_step
            else:  # real time: the newest allocation wins
                with self._cond:
                    named = self._allocations[-1].step if self._allocations else -1
            team_allocation = None
            # an allocation planned before its robot was spawned has nothing for it: not waited for (it may
            # never arrive, put before this agent's subscription reached its publisher)
            if named >= reply.step and gate.usable(tick.step, named):
                team_allocation = self._allocation_of(named)
            if team_allocation is not None:
                self._check_robots(team_allocation)
            allocation = team_allocation.for_robot(self.config.robot_id) if team_allocation else None
            mark(Phase.AGENT_INPUTS, tick.step)
            ticks = 1 if decided_step is None else min(MAX_DT_TICKS, max(1, tick.step - decided_step))
            decided_step = tick.step
            decision = behaviour.update(state, obj, allocation, ticks * info.control_period_s)
            mark(Phase.AGENT_DECIDED, tick.step)
            rid = self.config.robot_id
            # the command first: the simulator waits for it, while the status is read at the next plan
            self._pub_cmd.put(encode(key.sign(
                robot_id=rid, step=tick.step, next_step=next_decision(tick.step, every), q=decision.q,
                dq=decision.dq, kp=decision.kp, kd=decision.kd, tau=decision.tau)))  # fmt: skip
            shown = (decision.mode, decision.fallen, decision.in_contact)
            due = rid in tick.reporting if info.lockstep else realtime_reports.due(tick.step)
            if due or shown != reported:  # a change of mode is reported at once, for observers
                reported = shown
                self._pub_status.put(encode(AgentStatus(
                    robot_id=rid, step=tick.step, mode=decision.mode, in_contact=decision.in_contact,
                    contact_point=decision.contact_point, contact_normal=decision.contact_normal,
                    fallen=decision.fallen, face=self.config.face,
                    nominal_offset_m=self.config.offset_m, force_limit_n=decision.force_limit_n,
                    push_force_n=decision.push_force_n, width_m=kind.figures().width_m)))  # fmt: skip
            mark(Phase.AGENT_SENT, tick.step)

    def _check_robots(self, allocation: Allocation) -> None:
        """Count and log (once per allocation) force for robots the world has never had."""
        unknown = [r.robot_id for r in allocation.robots if r.robot_id not in self._robots_seen]
        if unknown:
            self.counters["unknown_robot_allocations"] += 1
            log.warning("allocation of step %d names robots not in the world: %s", allocation.step, unknown)

    def stop(self) -> None:
        self._stop = True
        self._wake()

    def close(self) -> None:
        self.counters["safe_ticks"] = self._gate.safe_ticks if self._gate is not None else 0
        self.node.close()
