"""Soak benchmark: a long lockstep run in which robots join and leave, watching memory and the loss counters.

``scripts/soak.py`` (and ``python -m quadteam.bench.soak``) runs it. The team: the simulator, the coordinator,
one permanent robot (r1), and a second slot that changes hands every ``period_s`` of simulated time. At each
multiple of the period the robot in the slot leaves and a new one joins:

- the new robot's agent *process* is started mid-run, ``lead_s`` of simulated time before its join, and
  asks to be spawned at its join time (the scenario lists it, so the simulator waits for it there);
- the old one leaves in turn by SIGTERM (a clean stop), SIGKILL (it dies), or its own ``--leave-at``.

While the run goes, the RSS of every process (``VmRSS`` of ``/proc/PID/status``) is sampled against the
simulated time. The report (``soak.json`` and the table ``soak.txt`` in ``--out``) gives, per process, the
RSS at its start and end, its maximum, its growth after a warm-up and its slope (MB per simulated minute);
and the counters every process publishes (``ProcessStats``, as in ``metrics.json``'s ``process_counters``)
with those that would show a lost, late or refused message, which must all stay 0 in lockstep. The
observer checks the wire too: it must see every tick and every object state, in order.

The launcher's own Zenoh session opens once the first processes run (as ``quadteam run`` does); the agents
started later are plain ``subprocess`` children (fork and exec at once, no descriptor inherited), so no
child shares anything of that session.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import signal
import sys
import threading
import time
from collections import Counter
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import zenoh

from coordinator.node import REPORT_MAX_AGE_S, CoordinatorConfig
from protocol.codec import decode
from protocol.errors import DecodeError, FieldError
from protocol.keys import RECORDER_ID
from protocol.messages import EventKind, Message, ObjectState, ProcessStats, WorldEvent, WorldTick
from protocol.process import on_stop_signal, plain_text, setup_logging
from protocol.scenario import RobotSpec, Scenario, load_scenario
from protocol.session import SessionOptions, open_session
from quadteam.team.feasibility import GRAVITY_MPS2
from quadteam.team.launcher import Launched, Team, free_tcp_port
from quadteam.team.run import RunOptions, agent_process, team_processes
from quadteam.team.supervision import Supervisor
from robot_agent.kinds import KIND_NAMES, kind_figures
from scenarios.box_world import box_world, write_world
from simulator.simulation import DEFAULT_CONTROL_PERIOD_S

log = logging.getLogger("soak")

HARNESS = "soak"
"""the soak's own process in the memory table"""

LEAVE_MODES = ("stop", "kill", "leave_at")
"""how the robots in the changing slot leave, in turn: SIGTERM, SIGKILL, their own scheduled leave"""

LOSS_COUNTERS = frozenset(
    {
        "missed_deadlines",  # simulator: a barrier answer later than the deadline
        "late_commands",  # simulator: a command for a tick already stepped
        "readmitted_nodes",  # simulator: a participant dropped from the barrier came back
        "rejected_messages",  # any process: a message refused by the decoder or the MAC check
        "replayed_commands",  # simulator: a command for a step at or before its robot's last accepted one
        "missing_reports",  # coordinator: a robot report that never came for a tick
        "missing_object_states",
        "rejected_reports",
        "missing_states",  # agents: a tick whose states never came
        "missing_allocations",
        "skipped_ticks",
        "unknown_robot_allocations",
        "injected_dropped",  # fault injection (never on in a soak)
        "injected_delayed",
    }
)
"""counters (of ``ProcessStats``) that count a message lost, late, refused or answered without"""

DEPARTURE_COUNTERS = {
    "older_reports_used": round(REPORT_MAX_AGE_S * CoordinatorConfig().rate_hz),
    "commands_after_leave": 1,
}
"""counters that a robot leaving also moves, with how many each departure may explain: the coordinator plans
on a robot's last report for up to 0.1 s of ticks that no longer list it, until the ``robot_left`` event
reaches it (with no missing report and no robot dropped, only a departure does that: 10 plans at 100 Hz);
the simulator ignores the one command a departed robot may have had in flight when its token went"""

LOSS_EVENTS = (EventKind.ROBOT_DROPPED, EventKind.DEADLINE_MISSED)
"""world events that only a missed deadline causes"""

SHOWN_COUNTERS = ("safe_ticks", "ticks_per_s", "real_time_factor")
"""other counters the table shows"""

OBJECT_SPEED_M_S = 0.02
PERMANENT_OFFSET_M = 0.2
SLOT_OFFSET_M = -0.2
SOAK_FRICTION = 0.3
LOAD_SHARE = 1 / 3
"""the box's sliding friction is this share of one robot's push limit: r1 pushes it alone between visits"""


@dataclass(frozen=True, slots=True)
class SoakOptions:
    """One soak run. Times are simulated seconds except ``sample_period_s`` (wall clock)."""

    out_dir: Path
    duration_s: float = 600.0
    period_s: float = 30.0
    """a robot leaves and another joins at every multiple of this"""
    robots: str = "pusher"
    lead_s: float = 5.0
    """how long before its join a robot's agent process is started"""
    warmup_s: float = 15.0
    """the first simulated seconds of each process's life, left out of its growth and slope"""
    sample_period_s: float = 1.0
    max_growth_mb: float = 16.0
    """flat: RSS rises at most this much after the warm-up"""
    max_slope_mb_per_min: float = 0.5
    """flat, for a process whose last half of life spans at least ``SLOPE_MIN_SPAN_S``: at most this slope"""
    deadline_s: float = 2.0
    namespace: str = "qt_soak"
    log_level: str = "info"

    def __post_init__(self) -> None:
        if self.robots not in KIND_NAMES:
            raise FieldError("robots", f"must be one of {list(KIND_NAMES)}, got {self.robots!r}")
        if not 20.0 <= self.duration_s <= 3600.0:
            raise FieldError("duration_s", f"must be in [20, 3600], got {self.duration_s}")
        if not 0.0 < self.period_s < self.duration_s:
            raise FieldError("period_s", f"must be in (0, duration_s), got {self.period_s}")
        if not 0.0 < self.lead_s < self.period_s:
            raise FieldError("lead_s", f"must be in (0, period_s), got {self.lead_s}")
        for name in ("warmup_s", "sample_period_s", "max_growth_mb", "max_slope_mb_per_min", "deadline_s"):
            if not getattr(self, name) > 0:
                raise FieldError(name, f"must be > 0, got {getattr(self, name)}")


SLOPE_MIN_SPAN_S = 120.0


@dataclass(frozen=True, slots=True)
class Visit:
    """One robot's stay in the changing slot: it joins at ``join_at_s`` and leaves at ``leave_at_s`` by
    ``leave_by`` (one of LEAVE_MODES, or "end": it stays until the run ends)."""

    robot_id: str
    join_at_s: float
    leave_at_s: float | None
    leave_by: str


def plan_visits(options: SoakOptions) -> tuple[Visit, ...]:
    """The changing slot's robots: one joins at each multiple of the period before the end, and leaves at
    the next one (the last stays to the end)."""
    joins = [k * options.period_s for k in range(1, math.ceil(options.duration_s / options.period_s))]
    joins = [t for t in joins if t < options.duration_s - 1e-9]
    visits = []
    for i, join in enumerate(joins):
        last = i == len(joins) - 1
        visits.append(
            Visit(
                robot_id=f"r{i + 2}",
                join_at_s=round(join, 6),
                leave_at_s=None if last else round(joins[i + 1], 6),
                leave_by="end" if last else LEAVE_MODES[i % len(LEAVE_MODES)],
            )
        )
    return tuple(visits)


def soak_mass_kg(kind: str) -> float:
    """The soak box's mass, kg: m = share F_lim / (mu g), rounded to 0.1 kg (4.1 kg for pushers)."""
    return round(LOAD_SHARE * kind_figures(kind).push_limit_n / (SOAK_FRICTION * GRAVITY_MPS2), 1)


def soak_scenario(options: SoakOptions, visits: tuple[Visit, ...]) -> Scenario:
    """The soak's scenario: a box of ``soak_mass_kg`` pushed slowly along x for the whole run, r1 and the
    visits."""
    duration = options.duration_s
    length = OBJECT_SPEED_M_S * (duration - 10.0)
    robots = [
        RobotSpec(id="r1", face="-x", offset_m=PERMANENT_OFFSET_M, start=(-1.3, 0.35, 0.0), join_at_s=0.0)
    ]
    for visit in visits:
        x = round(_desired_x(visit.join_at_s, duration, length) - 1.3, 3)
        leave_at = visit.leave_at_s if visit.leave_by == "leave_at" else None
        robots.append(RobotSpec(id=visit.robot_id, face="-x", offset_m=SLOT_OFFSET_M, start=(x, -1.5, 0.0),
                                join_at_s=visit.join_at_s, leave_at_s=leave_at))  # fmt: skip
    return box_world("soak", duration, robots, path_x_m=length, path_times_s=(5.0, duration - 5.0),
                     mass_kg=soak_mass_kg(options.robots), friction=SOAK_FRICTION,
                     ground_m=(-20.0, length + 20.0, -20.0, 20.0))  # fmt: skip


def _desired_x(t_s: float, duration_s: float, length_m: float) -> float:
    """x of the soak's desired trajectory at ``t_s``: still until 5 s, then at constant speed to 5 s before
    the end."""
    return length_m * min(1.0, max(0.0, (t_s - 5.0) / (duration_s - 10.0)))


def read_rss_mb(pid: int) -> float | None:
    """The resident set size of process ``pid`` in MB (VmRSS), or None if it is gone."""
    try:
        with open(f"/proc/{pid}/status") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        return None
    return None  # a zombie has no VmRSS


@dataclass(frozen=True, slots=True)
class MemorySample:
    """One RSS reading of a process at a simulated time."""

    sim_time_s: float
    rss_mb: float


@dataclass(frozen=True, slots=True)
class MemoryFigures:
    """A process's memory over its life: RSS at the first and last sample, maximum, growth after the
    warm-up (max after it minus the first sample after it), slope after the warm-up and over the last half
    of its life (least squares, MB per simulated minute; NaN with fewer than 3 samples), and whether that is
    flat: growth within ``max_growth_mb`` and, when the last half spans ``SLOPE_MIN_SPAN_S`` or more, its
    slope within ``max_slope_mb_per_min`` (bounded buffers fill during the first half; a leak goes on)."""

    process: str
    samples: int
    first_s: float
    last_s: float
    start_mb: float
    end_mb: float
    max_mb: float
    growth_mb: float
    slope_mb_per_min: float
    late_slope_mb_per_min: float
    flat: bool


def memory_figures(name: str, samples: list[MemorySample], options: SoakOptions) -> MemoryFigures:
    """The figures of ``samples`` (in time order, at least one), judged against ``options``' bounds."""
    first, last = samples[0], samples[-1]
    after = [s for s in samples if s.sim_time_s >= first.sim_time_s + options.warmup_s] or [last]
    growth = max(s.rss_mb for s in after) - after[0].rss_mb
    middle = (first.sim_time_s + last.sim_time_s) / 2
    late = [s for s in samples if s.sim_time_s >= middle]
    late_slope = _slope(late)
    flat = growth <= options.max_growth_mb and (
        last.sim_time_s - middle < SLOPE_MIN_SPAN_S
        or math.isnan(late_slope)
        or late_slope <= options.max_slope_mb_per_min
    )
    return MemoryFigures(
        process=name,
        samples=len(samples),
        first_s=first.sim_time_s,
        last_s=last.sim_time_s,
        start_mb=first.rss_mb,
        end_mb=last.rss_mb,
        max_mb=max(s.rss_mb for s in samples),
        growth_mb=growth,
        slope_mb_per_min=_slope(after),
        late_slope_mb_per_min=late_slope,
        flat=flat,
    )


def memory_problems(memory: list[MemoryFigures]) -> list[str]:
    """One line per team process whose memory is not flat. The soak's own process (its launcher and
    observer, which keep every sample) is measured and shown, not judged: it is not part of the team."""
    return [
        f"{m.process}: memory not flat (growth {m.growth_mb:.1f} MB, {m.slope_mb_per_min:.3f} MB/min)"
        for m in memory
        if not m.flat and m.process != HARNESS
    ]


def _slope(samples: list[MemorySample]) -> float:
    if len(samples) < 3:
        return math.nan
    t = [s.sim_time_s / 60.0 for s in samples]
    m = [s.rss_mb for s in samples]
    t_mean, m_mean = sum(t) / len(t), sum(m) / len(m)
    var = sum((x - t_mean) ** 2 for x in t)
    if var == 0.0:
        return math.nan
    return sum((x - t_mean) * (y - m_mean) for x, y in zip(t, m, strict=True)) / var


def losses(counters: dict[str, dict[str, float]]) -> dict[str, dict[str, float]]:
    """The non-zero loss counters (LOSS_COUNTERS) of each process that has any."""
    found = {
        pid: {name: value for name, value in values.items() if name in LOSS_COUNTERS and value != 0}
        for pid, values in counters.items()
    }
    return {pid: values for pid, values in found.items() if values}


@dataclass(frozen=True, slots=True)
class WireCheck:
    """What the observer saw of the lockstep stream: ticks, their gaps, object states."""

    ticks: int
    tick_gaps: int
    """ticks that did not name the one seen before as the one put before them (``WorldTick.previous_step``)"""
    object_states: int
    expected_ticks: int
    """the ticks the simulator put (its final ``ticks_put``; -1: it published no final counters)"""


@dataclass(frozen=True, slots=True)
class SoakReport:
    """Everything a soak run measured; ``ok`` when memory is flat and nothing was lost."""

    options: dict[str, Any]
    sim_time_s: float
    wall_time_s: float
    visits: list[dict[str, Any]]
    exit_codes: dict[str, int | None]
    memory: list[MemoryFigures]
    counters: dict[str, dict[str, float]]
    """each process's last ProcessStats; an agent that was killed never published its final ones"""
    losses: dict[str, dict[str, float]]
    loss_events: dict[str, int]
    events: dict[str, int]
    wire: WireCheck
    departed: list[dict[str, Any]]
    failure: str | None = None
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["ok"] = self.ok
        return data

    def table(self) -> str:
        """The report as text: the memory table, the counters and what went wrong."""
        out = [
            f"soak: {self.sim_time_s:.1f} s simulated in {self.wall_time_s:.0f} s wall, "
            f"{len(self.visits)} robots joined mid-run, {sum(v['leave_by'] != 'end' for v in self.visits)} "
            f"left ({', '.join(f'{n} {m}' for m, n in Counter(v['leave_by'] for v in self.visits).items())})",
            "",
            f"{'process':<14}{'from s':>8}{'to s':>8}{'start MB':>10}{'end MB':>9}{'max MB':>9}"
            f"{'growth MB':>11}{'MB/min':>9}{'late':>8}  flat",
        ]
        for m in self.memory:
            judged = " (the soak itself: not judged)" if m.process == HARNESS else ""
            out.append(
                f"{m.process:<14}{m.first_s:>8.1f}{m.last_s:>8.1f}{m.start_mb:>10.1f}{m.end_mb:>9.1f}"
                f"{m.max_mb:>9.1f}{m.growth_mb:>11.1f}{m.slope_mb_per_min:>9.3f}{m.late_slope_mb_per_min:>8.3f}"
                f"  {'yes' if m.flat else 'NO'}{judged}"
            )
        out += ["", "counters (last ProcessStats of each process; loss counters marked *, departure ones +):"]
        for pid, values in self.counters.items():
            shown = ", ".join(
                f"{'*' if n in LOSS_COUNTERS else '+' if n in DEPARTURE_COUNTERS else ''}{n}={v:g}"
                for n, v in values.items()
                if n in LOSS_COUNTERS or n in DEPARTURE_COUNTERS or n in SHOWN_COUNTERS
            )
            out.append(f"  {pid}: {shown}")
        reported = set(self.counters)
        silent = [v["robot_id"] for v in self.visits if v["robot_id"] not in reported]
        if silent:
            out.append(f"  no final counters (killed): {', '.join(silent)}")
        w = self.wire
        out += [
            "",
            f"wire: {w.ticks} of {w.expected_ticks} ticks seen, {w.tick_gaps} gaps, {w.object_states} object "
            f"states; events: {dict(self.events)}",
            f"loss counters non-zero: {self.losses or 'none'}; loss events: {self.loss_events or 'none'}",
            "result: "
            + ("OK (memory flat, nothing lost)" if self.ok else "FAILED: " + "; ".join(self.problems)),
        ]
        return "\n".join(out) + "\n"


class Observer:
    """The soak's Zenoh observer: the current simulated time, every tick's step, the world events and each
    process's last counters; it runs ``on_tick`` (from Zenoh's thread) at each tick."""

    def __init__(self, options: SessionOptions, on_tick: Any) -> None:
        self.session = open_session(options)
        keys = options.keys
        self.on_tick = on_tick
        self._lock = threading.Lock()
        self.sim_time_s = 0.0
        self.ticks = 0
        self.tick_gaps = 0
        self.object_states = 0
        self.last_step = -1
        """the step of the newest tick seen (-1: none), which the next one must name as the one before"""
        self.events: list[WorldEvent] = []
        self.stats: dict[str, ProcessStats] = {}
        self.undecodable = 0
        self._subs = [
            self.session.declare_subscriber(keys.tick, self._on_tick),
            self.session.declare_subscriber(keys.object_state, self._on_object),
            self.session.declare_subscriber(keys.world_events, self._on_event),
            self.session.declare_subscriber(keys.all_stats, self._on_stats),
        ]
        self.token = self.session.liveliness().declare_token(keys.observer_alive(RECORDER_ID))

    def _decode(self, sample: zenoh.Sample, kind: type[Message]) -> Any:
        try:
            return decode(sample.payload.to_bytes(), kind)
        except DecodeError as exc:
            log.warning("undecodable %s: %s", sample.key_expr, exc)
            with self._lock:
                self.undecodable += 1
            return None

    def _on_tick(self, sample: zenoh.Sample) -> None:
        tick = self._decode(sample, WorldTick)
        if tick is None:
            return
        with self._lock:
            if tick.previous_step != self.last_step:
                self.tick_gaps += 1
            self.last_step = tick.step
            self.ticks += 1
            self.sim_time_s = tick.sim_time_s
        self.on_tick(tick)

    def _on_object(self, sample: zenoh.Sample) -> None:
        if self._decode(sample, ObjectState) is not None:
            with self._lock:
                self.object_states += 1

    def _on_event(self, sample: zenoh.Sample) -> None:
        if (event := self._decode(sample, WorldEvent)) is not None:
            with self._lock:
                self.events.append(event)

    def _on_stats(self, sample: zenoh.Sample) -> None:
        if (stats := self._decode(sample, ProcessStats)) is not None:
            with self._lock:
                self.stats[stats.participant_id] = stats

    def now(self) -> float:
        with self._lock:
            return self.sim_time_s

    def close(self) -> None:
        self.token.undeclare()
        for sub in self._subs:
            sub.undeclare()
        self.session.close()


class Soak:
    """One soak run: start the team, start and end the visits on time, sample memory, report."""

    def __init__(self, options: SoakOptions) -> None:
        self.options = options
        self.visits = plan_visits(options)
        out = options.out_dir
        out.mkdir(parents=True, exist_ok=True)
        self.scenario_path = out / "scenario.toml"
        write_world(soak_scenario(options, self.visits), self.scenario_path)
        self.scenario: Scenario = load_scenario(str(self.scenario_path))
        self.run_options = RunOptions(robots=options.robots, namespace=options.namespace,
                                      log_level=options.log_level, deadline_s=options.deadline_s,
                                      progress=False)  # fmt: skip
        self.endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
        self.team = Team(out / "logs")
        self.samples: dict[str, list[MemorySample]] = {}
        self.agents: dict[str, Launched] = {}
        self._left: set[str] = set()
        self._lock = threading.Lock()
        self._stop = threading.Event()

    def _robot(self, robot_id: str) -> RobotSpec:
        return next(r for r in self.scenario.robots if r.id == robot_id)

    def _on_tick(self, tick: WorldTick) -> None:
        """Make the visits that leave by a signal leave at their tick (Zenoh's thread: only signals here)."""
        for visit in self.visits:
            if visit.leave_by not in ("stop", "kill") or visit.robot_id in self._left:
                continue
            if visit.leave_at_s is not None and tick.sim_time_s >= visit.leave_at_s - 1e-9:
                with self._lock:
                    agent = self.agents.get(visit.robot_id)
                if agent is None or agent.popen.poll() is not None:
                    continue
                self._left.add(visit.robot_id)
                agent.popen.send_signal(signal.SIGTERM if visit.leave_by == "stop" else signal.SIGKILL)
                log.info("%s: %s at %.3f s", visit.robot_id, visit.leave_by, tick.sim_time_s)

    def _sample(self, now_s: float) -> None:
        processes = [(p.spec.name, p.popen.pid) for p in self.team.processes if p.popen.poll() is None]
        for name, pid in [*processes, (HARNESS, os.getpid())]:
            rss = read_rss_mb(pid)
            if rss is not None:
                self.samples.setdefault(name, []).append(MemorySample(now_s, rss))

    def run(self) -> SoakReport:
        """Run the soak to its end (or a stop signal) and return its report; leaves no process."""
        options = self.options
        permanent = replace(self.scenario, robots=(self._robot("r1"),))
        for spec in team_processes(permanent, str(self.scenario_path), self.run_options, self.endpoint):
            launched = self.team.start(spec)
            if spec.name.startswith("agent-"):
                self.agents["r1"] = launched
        simulator = self.team.processes[0]
        supervisor = Supervisor(self.team)
        wall0 = time.monotonic()
        observer = Observer(
            SessionOptions(connect=(self.endpoint,), namespace=options.namespace), self._on_tick
        )
        next_sample = 0.0

        def between_checks() -> None:
            """Start each visiting agent ``lead_s`` before its join; sample the processes' memory."""
            nonlocal next_sample
            now_s = observer.now()
            for visit in self.visits:
                if visit.robot_id not in self.agents and now_s >= visit.join_at_s - options.lead_s:
                    spec = agent_process(self._robot(visit.robot_id), self.run_options, self.endpoint)
                    with self._lock:
                        self.agents[visit.robot_id] = self.team.start(spec)
                    log.info("%s: agent process started at %.3f s", visit.robot_id, now_s)
            if time.monotonic() >= next_sample:
                self._sample(now_s)
                next_sample = time.monotonic() + options.sample_period_s

        try:
            failure = supervisor.watch(simulator, between_checks, self._stop.is_set, period_s=0.05)
            for p in self.team.processes[1:]:  # the others end on their own when the run ends
                self.team.wait(p, timeout_s=15.0)
            supervisor.fatal()
            time.sleep(1.0)  # the final counters of the last processes to close
        finally:
            self.team.stop()
            observer.close()
        wall = time.monotonic() - wall0
        if self._stop.is_set() and failure is None:
            failure = "stopped by a signal before the run ended"
        return self._report(observer, supervisor, wall, failure)

    def stop(self) -> None:
        self._stop.set()

    def _report(
        self, observer: Observer, supervisor: Supervisor, wall_s: float, failure: str | None
    ) -> SoakReport:
        options = self.options
        memory = [memory_figures(name, samples, options) for name, samples in self.samples.items() if samples]
        counters = {pid: s.as_dict() for pid, s in sorted(observer.stats.items())}
        events = Counter(e.kind for e in observer.events)
        loss_events = {k: events[k] for k in LOSS_EVENTS if events[k]}
        expected = int(counters.get("simulator", {}).get("ticks_put", -1))
        wire = WireCheck(observer.ticks, observer.tick_gaps, observer.object_states, expected)
        exit_codes = {p.spec.name: p.popen.returncode for p in self.team.processes}
        found = losses(counters)
        problems = [] if failure is None else [failure]
        problems += memory_problems(memory)
        problems += [f"{pid}: loss counters {values}" for pid, values in found.items()]
        departures = sum(v.leave_by != "end" for v in self.visits)
        for pid, values in counters.items():
            problems += [f"{pid}: {name} = {value:g}, more than the {departures} departures explain"
                         for name, value in values.items()
                         if value > DEPARTURE_COUNTERS.get(name, math.inf) * departures]  # fmt: skip
        problems += [f"{n} {kind} events" for kind, n in loss_events.items()]
        if observer.undecodable:
            problems.append(f"{observer.undecodable} undecodable messages seen")
        if wire.tick_gaps or wire.ticks != expected or wire.object_states != expected:
            problems.append(f"wire: {wire}")
        problems += self._exit_problems(exit_codes)
        joined = {e.subject: e for e in observer.events if e.kind == EventKind.ROBOT_JOINED}
        left = {e.subject for e in observer.events if e.kind == EventKind.ROBOT_LEFT}
        for visit in self.visits:
            event = joined.get(visit.robot_id)
            if event is None or abs(event.sim_time_s - visit.join_at_s) > 1.05 * DEFAULT_CONTROL_PERIOD_S:
                problems.append(f"{visit.robot_id}: did not join at {visit.join_at_s} s ({event})")
            if visit.leave_by != "end" and visit.robot_id not in left:
                problems.append(f"{visit.robot_id}: never left")
        return SoakReport(
            options={k: str(v) if isinstance(v, Path) else v for k, v in asdict(options).items()},
            sim_time_s=observer.now(),
            wall_time_s=wall_s,
            visits=[asdict(v) for v in self.visits],
            exit_codes=exit_codes,
            memory=memory,
            counters=counters,
            losses=found,
            loss_events=loss_events,
            events=dict(events),
            wire=wire,
            departed=[asdict(d) for d in supervisor.departures],
            failure=failure,
            problems=problems,
        )

    def _exit_problems(self, exit_codes: dict[str, int | None]) -> list[str]:
        expected = {
            f"agent-{v.robot_id}": -signal.SIGKILL if v.leave_by == "kill" else 0 for v in self.visits
        }
        return [
            f"{name} exited with {code}, expected {expected.get(name, 0)}"
            for name, code in exit_codes.items()
            if code != expected.get(name, 0)
        ]


def run_soak(options: SoakOptions, stop_on_signal: bool = False) -> SoakReport:
    """Run a soak and write ``soak.json`` and ``soak.txt`` to ``options.out_dir``; with ``stop_on_signal``
    SIGINT and SIGTERM end it early (still stopping every process and writing the report)."""
    soak = Soak(options)
    if stop_on_signal:
        on_stop_signal(soak.stop)
    report = soak.run()
    (options.out_dir / "soak.json").write_text(json.dumps(report.to_json(), indent=2, default=str) + "\n")
    (options.out_dir / "soak.txt").write_text(report.table())
    return report


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="scripts/soak.py", description=plain_text(__doc__),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    parser.add_argument("--out", type=Path, required=True, help="folder for soak.json, soak.txt and logs/")
    parser.add_argument("--duration", type=float, default=600.0, help="simulated s (default: 600)")
    parser.add_argument("--period", type=float, default=30.0, help="a robot joins and leaves every this s")
    parser.add_argument(
        "--robot",
        "--robots",
        dest="robots",
        choices=KIND_NAMES,
        default="a1",
        help="robot kind (default: a1)",
    )
    parser.add_argument("--warmup", type=float, help="simulated s left out of each process's slope "
                        "(default: half the period)")  # fmt: skip
    parser.add_argument("--max-growth", type=float, default=16.0, help="MB after the warm-up (default: 16)")
    parser.add_argument("--max-slope", type=float, default=0.5, help="MB per simulated minute (default: 0.5)")
    parser.add_argument("--deadline", type=float, default=2.0,
                        help="the barrier's deadline, wall s (default: 2, as quadteam run)")  # fmt: skip
    parser.add_argument("--log-level", choices=("debug", "info", "warning", "error"), default="info")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the soak; print the table; exit 0 if memory stayed flat and nothing was lost, else 1."""
    args = build_parser().parse_args(argv)
    setup_logging(args.log_level, "soak")
    options = SoakOptions(
        out_dir=args.out,
        duration_s=args.duration,
        period_s=args.period,
        robots=args.robots,
        lead_s=min(5.0, args.period / 2),
        warmup_s=args.warmup if args.warmup is not None else args.period / 2,
        max_growth_mb=args.max_growth,
        max_slope_mb_per_min=args.max_slope,
        deadline_s=args.deadline,
        log_level=args.log_level,
    )
    report = run_soak(options, stop_on_signal=True)
    sys.stdout.write(report.table())
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
