"""Faults injected into a running team of real processes over Zenoh, and what the team does about them.

Each test starts every process itself on loopback, records the run as the recorder does, injects one fault
(a signal to one process) and checks the outcome in the recorded log.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from protocol.faults import FAULTS_ENV
from protocol.messages import (
    AgentStatus,
    Allocation,
    Message,
    ObjectState,
    ProcessStats,
    RobotState,
    WorldEvent,
    WorldTick,
)
from protocol.scenario import load_scenario
from protocol.session import open_session
from quadteam.recording.recorder import Recorder, read_records
from quadteam.report.metrics import compute_metrics
from quadteam.team.launcher import Launched, ProcessSpec
from robot_agent.pusher.behaviour import PUSHER

from helpers.detection import record_detection
from helpers.driver import TeamRun
from helpers.progress import STALL_S, RunProgress
from helpers.worlds import every_tick_put, write_scenario

pytestmark = pytest.mark.system

CONTROL_PERIOD_S = 0.002
HUNG_TICKS = 300
"""how long a hung agent stays stopped once the barrier has dropped it, ticks (0.6 s simulated)"""


class Observer:
    """Records the team's traffic to an MCAP file like the recorder, calling ``on_message`` as it comes."""

    def __init__(self, team: TeamRun, on_message: Callable[[str, Message], None]) -> None:
        self.path = team.tmp / "run.mcap"
        self.session = open_session(team.session_options())
        keys = team.session_options().keys
        self.recorder = Recorder(self.session, keys, self.path, on_message)
        self.token = self.session.liveliness().declare_token(keys.observer_alive("recorder"))

    def close(self) -> list[Message]:
        self.token.undeclare()
        self.recorder.close()
        self.session.close()
        return [r.message() for r in read_records(self.path)]


@pytest.fixture
def team(tmp_path: Path) -> Iterator[TeamRun]:
    run = TeamRun(tmp_path)
    yield run
    for p in run.team.processes:  # a test that failed half-way may leave a process stopped
        if p.popen.poll() is None:
            p.popen.send_signal(signal.SIGCONT)
    run.stop()
    assert all(p.popen.poll() is not None for p in run.team.processes)


def _coordinator(
    team: TeamRun, scenario: Path, name: str = "coordinator", *extra: str, env: dict[str, str] | None = None
) -> Launched:
    args = (str(scenario), "--connect", team.endpoint, "--namespace", team.namespace, "--wait-timeout", "30")
    return team.team.start(ProcessSpec(name, "coordinator", (*args, *extra)), env)


def _at_time(sim_time_s: float, action: Callable[[], None]) -> Callable[[str, Message], None]:
    """An ``on_message`` that runs ``action`` once, at the first tick at or after ``sim_time_s``."""
    done = threading.Event()

    def on_message(_key: str, message: Message) -> None:
        if isinstance(message, WorldTick) and message.sim_time_s >= sim_time_s and not done.is_set():
            done.set()
            action()

    return on_message


def _newest_before(states: dict[int, ObjectState], step: int) -> ObjectState:
    """The newest of ``states`` (by step) before ``step``: a tick nobody answers puts no state."""
    return states[max(s for s in states if s < step)]


def _statuses(messages: list[Message], robot_id: str) -> list[AgentStatus]:
    return [m for m in messages if isinstance(m, AgentStatus) and m.robot_id == robot_id]


def test_coordinator_killed_agent_goes_safe_within_0_1_s_and_resumes_when_it_restarts(team: TeamRun) -> None:
    scenario = write_scenario(team.tmp / "wire.toml", duration=9.0)
    team.simulator(scenario, "--expect", "coordinator", "--expect", "recorder")
    first = _coordinator(team, scenario)
    agent = team.agent("r1", "--start=-1.3,0,0")
    observer = Observer(team, _at_time(3.0, first.popen.kill))
    try:
        assert team.wait(first) == -9, team.logs()
        second = _coordinator(team, scenario, "coordinator-2")  # a fresh planner, mid-run
        assert team.wait(team.team.processes[0]) == 0, team.logs()
        assert team.team.wait(agent, 15.0) == 0 and team.team.wait(second, 15.0) == 0, team.logs()
    finally:
        messages = observer.close()
    steps = sorted(m.step for m in messages if isinstance(m, Allocation))
    gap = max(range(1, len(steps)), key=lambda i: steps[i] - steps[i - 1])
    last_before, first_after = steps[gap - 1], steps[gap]
    # the kill at 3 s, as the observer saw it and as fast as the run then went on (0.1 s of it at most)
    assert 1400 <= last_before <= 1550 and first_after - last_before > 50
    statuses = _statuses(messages, "r1")
    assert any(s.mode == "push" for s in statuses if s.step <= last_before)
    safe = next(s.step for s in statuses if s.step > last_before and s.mode == "idle")
    record_detection("agent safe after the last allocation", (safe - last_before) * CONTROL_PERIOD_S,
                     "s simulated")  # fmt: skip
    assert (safe - last_before) * CONTROL_PERIOD_S <= 0.1
    between = [s for s in statuses if safe <= s.step < first_after]
    assert between and all(s.mode == "idle" for s in between)  # no push on stale forces
    back = next(s.step for s in statuses if s.step > first_after and s.mode == "push")  # back to work
    record_detection("agent pushing after the restarted coordinator's first allocation",
                     (back - first_after) * CONTROL_PERIOD_S, "s simulated")  # fmt: skip
    poses = {m.step: m for m in messages if isinstance(m, ObjectState)}
    assert abs(_newest_before(poses, first_after).velocity[0]) < 0.02  # nobody pushed it while it was away
    assert _newest_before(poses, 9 * 500).pose[0] > poses[first_after].pose[0] + 0.05  # pushed again after


def test_simulator_killed_agent_and_coordinator_exit_at_once_saying_so(team: TeamRun) -> None:
    scenario = write_scenario(team.tmp / "wire.toml", duration=30.0)
    simulator = team.simulator(scenario, "--expect", "coordinator", "--expect", "recorder")
    coordinator = _coordinator(team, scenario)
    agent = team.agent("r1", "--start=-1.3,0,0")
    killed_at: list[float] = []

    def kill() -> None:
        simulator.popen.kill()
        killed_at.append(time.monotonic())

    observer = Observer(team, _at_time(1.0, kill))
    try:
        assert team.wait(simulator) == -9, team.logs()
        exits = {}
        for p in (agent, coordinator):
            assert team.team.wait(p, 5.0) == 1, team.logs()
            exits[p.spec.name] = time.monotonic() - killed_at[0]
    finally:
        observer.close()
    # the liveliness token goes with the TCP link at once; 0.25 s is left for a clean run_end to arrive first.
    # About 0.4 s on a quiet machine (README); the bound leaves room for a loaded one, this is no benchmark.
    for process, seconds in exits.items():
        record_detection(f"{process} exited after the simulator's kill", seconds, "s wall")
    assert all(0.2 < t < 3.0 for t in exits.values()), exits
    for p in (agent, coordinator):
        assert "the simulator went away without ending the run" in p.tail(2), p.tail(2)


def test_a_hung_agent_is_dropped_gets_no_force_and_is_readmitted_when_it_resumes(team: TeamRun) -> None:
    # it is stopped at 2 s and resumed HUNG_TICKS after its drop (about 2.6 s): seconds of simulated time
    # are left for the re-admitted robot to push again, however fast or slow the machine runs the team
    scenario = write_scenario(team.tmp / "wire.toml", duration=10.0, late_join_at=0.0)
    team.simulator(scenario, "--expect", "coordinator", "--expect", "recorder", "--deadline", "0.25",
                   "--max-misses", "2")  # fmt: skip
    _coordinator(team, scenario)
    team.agent("r1", "--start=-1.3,0,0")
    victim = team.agent("r2", "--start=-1.3,1.5,0", "--offset=0.2")
    stopped = threading.Event()

    stopped_at: list[float] = []

    def hang() -> None:
        victim.popen.send_signal(signal.SIGSTOP)
        stopped_at.append(time.monotonic())
        stopped.set()

    dropped_wall: list[float] = []
    dropped_step: list[int] = []
    readmitted_wall: list[float] = []
    long_gone = threading.Event()
    hang_at_2_s = _at_time(2.0, hang)

    def on_message(key: str, message: Message) -> None:
        hang_at_2_s(key, message)
        if isinstance(message, WorldEvent) and message.subject == "r2":
            if message.kind == "robot_dropped":
                dropped_wall.append(time.monotonic())
                dropped_step.append(message.step)
            elif message.kind == "robot_joined" and "re-admitted" in message.detail:
                readmitted_wall.append(time.monotonic())
        if isinstance(message, WorldTick) and dropped_step and message.step >= dropped_step[0] + HUNG_TICKS:
            long_gone.set()

    observer = Observer(team, on_message)
    try:
        assert stopped.wait(60.0), team.logs()
        # the barrier goes on without it: ticks, not wall seconds, say how long it has been gone
        assert long_gone.wait(STALL_S), team.logs()
        victim.popen.send_signal(signal.SIGCONT)
        resumed_at = time.monotonic()
        codes = team.wait_all()
        assert set(codes.values()) == {0}, team.logs()
    finally:
        messages = observer.close()
    events = [m for m in messages if isinstance(m, WorldEvent) and m.subject == "r2"]
    dropped = next(e for e in events if e.kind == "robot_dropped")
    back = next(e for e in events if e.kind == "robot_joined" and "re-admitted" in e.detail)
    record_detection("dropped from the barrier after SIGSTOP (2 x 0.25 s deadline)",
                     dropped_wall[0] - stopped_at[0], "s wall")  # fmt: skip
    record_detection("re-admitted after SIGCONT", readmitted_wall[0] - resumed_at, "s wall")
    assert (
        dropped.sim_time_s >= 2.0 and "missed 2 deadlines" in dropped.detail and "damping" in dropped.detail
    )
    assert back.step > dropped.step + 100  # the run went on meanwhile: no frozen lockstep
    # once dropped, its motors only damp (the simulator's watchdog): -kd dq, no held push, for the
    # HUNG_TICKS it stays stopped, after which its late commands drive it again
    damped = [m for m in messages if isinstance(m, RobotState) and m.robot_id == "r2"
              and dropped.step + 2 <= m.step < dropped.step + 100]  # fmt: skip
    limits = (40.0, 40.0, 15.0)  # the pusher's motors: x and y force, yaw torque
    assert damped and all(  # tau is of the last physics step, dq of the state: 1 ms apart
        abs(tau) <= 0.1 * limit * (abs(dq) + 0.05)
        for m in damped
        for tau, dq, limit in zip(m.joint_tau, m.joint_dq, limits, strict=True)
    )
    ticks = {m.step: m for m in messages if isinstance(m, WorldTick)}
    assert all("r2" not in t.robots for s, t in ticks.items() if dropped.step < s < back.step)
    allocations = [m for m in messages if isinstance(m, Allocation)]
    # a robot the tick no longer lists is planned for 0.1 s at most (50 ticks), on its last report
    assert all(m.for_robot("r2") is None for m in allocations if dropped.step + 60 < m.step <= back.step)
    assert any(
        (r := m.for_robot("r2")) is not None and r.force_n > 0
        for m in allocations
        if m.step > back.step + 100
    )
    ticks_put = [m for m in messages if isinstance(m, WorldTick)]
    assert every_tick_put(ticks_put)  # the run went on
    assert ticks_put[-1].step >= 5000 - 5
    assert sum(isinstance(m, ObjectState) for m in messages) == len(ticks_put)


def test_with_messages_dropped_and_delayed_the_team_finishes_and_counts_what_it_met(team: TeamRun) -> None:
    # the pusher reaches the box at 2.5 s; 3.5 s more to push, as the lost messages slow it down on a loaded
    # machine (with 4 s in all, one clean-clone CI run of 2 ended with the box not moved)
    scenario = write_scenario(team.tmp / "wire.toml", duration=6.0)
    faults = {FAULTS_ENV: "drop=0.02,delay=0.05,delay_s=0.005,seed=7"}
    # short waits everywhere: a lost message costs one deadline, not the lockstep's patient default
    team.simulator(scenario, "--expect", "coordinator", "--expect", "recorder", "--deadline", "0.05")
    _coordinator(team, scenario, "coordinator", "--report-timeout", "0.05", env=faults)
    agent_args = ("--id", "r1", "--robot", "pusher", "--start=-1.3,0,0", "--connect", team.endpoint,
                  "--namespace", team.namespace, "--input-timeout", "0.05")  # fmt: skip
    team.team.start(ProcessSpec("agent-r1", "robot_agent", agent_args), faults)
    observer = Observer(team, lambda _key, _message: None)
    try:
        codes = team.wait_all()
        assert set(codes.values()) == {0}, team.logs()
    finally:
        messages = observer.close()
    stats = {m.participant_id: m.as_dict() for m in messages if isinstance(m, ProcessStats)}  # the last ones
    for participant in ("r1", "coordinator"):
        assert stats[participant]["injected_dropped"] > 0 and stats[participant]["injected_delayed"] > 0
    by_agent, by_coordinator = stats["r1"]["injected_dropped"], stats["coordinator"]["injected_dropped"]
    dropped = by_agent + by_coordinator
    # a lost command costs a deadline or two (the robot answers the next tick, put for it after the miss); a
    # lost StepDone up to five: the barrier waits for the coordinator at each tick until its next plan tick
    assert 0 < stats["simulator"]["missed_deadlines"] <= 2 * by_agent + 5 * by_coordinator
    record_detection(f"missed deadlines (0.05 s each) for {dropped:g} dropped publications",
                     stats["simulator"]["missed_deadlines"], "count")  # fmt: skip
    states = [m for m in messages if isinstance(m, ObjectState)]
    assert states[-1].step >= 3000 - 5 and states[-1].pose[0] > 0.05  # the run finished, and the team pushed


def test_a_hung_coordinator_sends_the_agents_safe_within_0_1_s_and_they_push_again_after(
    team: TeamRun,
) -> None:
    scenario = write_scenario(team.tmp / "wire.toml", duration=10.0)
    team.simulator(scenario, "--expect", "coordinator", "--expect", "recorder", "--deadline", "0.25",
                   "--max-misses", "2")  # fmt: skip
    coordinator = _coordinator(team, scenario)
    team.agent("r1", "--start=-1.3,0,0")
    stopped = threading.Event()
    stopped_at: list[float] = []
    safe_wall: list[float] = []

    def hang() -> None:
        coordinator.popen.send_signal(signal.SIGSTOP)
        stopped_at.append(time.monotonic())
        stopped.set()

    hang_at_3_s = _at_time(3.0, hang)

    newest_tick: list[float] = [0.0]
    dropped_seen = threading.Event()

    def on_message(key: str, message: Message) -> None:
        hang_at_3_s(key, message)
        if isinstance(message, WorldTick):
            newest_tick[0] = message.sim_time_s
        if isinstance(message, WorldEvent) and message.kind == "robot_dropped":
            dropped_seen.set()  # the coordinator: the only one that hangs
        if stopped.is_set() and not safe_wall and isinstance(message, AgentStatus) and message.mode == "idle":
            safe_wall.append(time.monotonic())

    observer = Observer(team, on_message)
    try:
        assert stopped.wait(60.0), team.logs()
        assert dropped_seen.wait(60.0), team.logs()  # past the deadlines: the barrier goes on without it
        # long enough in simulated time for the object to come to rest, however fast or slowly the machine
        # runs, and not so long that the run ends before the team has pushed again
        deadline = time.monotonic() + 60.0
        while newest_tick[0] < 4.0 and time.monotonic() < deadline:
            time.sleep(0.005)
        coordinator.popen.send_signal(signal.SIGCONT)
        codes = team.wait_all()
        assert set(codes.values()) == {0}, team.logs()  # no frozen run, and the coordinator carried on
    finally:
        messages = observer.close()
    steps = sorted(m.step for m in messages if isinstance(m, Allocation))
    gap = max(range(1, len(steps)), key=lambda i: steps[i] - steps[i - 1])
    last_before, first_after = steps[gap - 1], steps[gap]
    # the hang at 3 s as the observer saw it (later in the run, on a loaded machine), then the resume
    assert last_before >= 1490 and first_after - last_before > 50
    events = [m for m in messages if isinstance(m, WorldEvent) and m.kind != "deadline_missed"]
    dropped = [m for m in events if m.kind == "robot_dropped" and m.subject == "coordinator"]
    # dropped by the deadline after the hang began: on a loaded machine the barrier may have dropped the slow
    # coordinator a few ticks before it was stopped (its last allocations then came from outside the barrier)
    assert any(1490 <= m.step < first_after and "missed 2 deadlines" in m.detail for m in dropped), (
        last_before, first_after, dropped)  # fmt: skip
    statuses = _statuses(messages, "r1")
    assert any(s.mode == "push" for s in statuses if s.step <= last_before)
    # the ticks name the newest allocation whose author answered the barrier: the agents act on that one
    ticks = {m.step: m for m in messages if isinstance(m, WorldTick)}
    named = ticks[first_after].allocation_step
    assert named <= last_before
    # that allocation is acted on up to 0.1 s old (--max-allocation-age), not one tick more: from then on
    # until the coordinator is back the robot holds a safe stance, no push on stale forces
    stale = named + round(0.1 / CONTROL_PERIOD_S) + 1
    between = [s for s in statuses if stale <= s.step < first_after]
    assert between and all(s.mode == "idle" for s in between)
    safe = first_after  # where the run of safe ticks that lasts until the coordinator's return begins
    for status in reversed([s for s in statuses if named < s.step < first_after]):
        if status.mode != "idle":
            break
        safe = status.step
    assert safe < stale + PUSHER.control_every(CONTROL_PERIOD_S)  # its first decision from the stale tick on
    record_detection("agent safe after the allocation its ticks name", (safe - named) * CONTROL_PERIOD_S,
                     "s simulated")  # fmt: skip
    # the next allocation was due a coordinator period (5 ticks) after it: safe within 0.1 s of going without
    record_detection("agent safe after the allocation that never came was due",
                     (safe - named - 5) * CONTROL_PERIOD_S, "s simulated")  # fmt: skip
    record_detection("agent safe after the SIGSTOP", safe_wall[0] - stopped_at[0], "s wall")
    back = next(s.step for s in statuses if s.step > first_after and s.mode == "push")
    record_detection("agent pushing after the resumed coordinator's first allocation",
                     (back - first_after) * CONTROL_PERIOD_S, "s simulated")  # fmt: skip
    poses = {m.step: m for m in messages if isinstance(m, ObjectState)}
    assert abs(_newest_before(poses, first_after).velocity[0]) < 0.02  # nobody pushed it while it hung
    assert _newest_before(poses, 10 * 500).pose[0] > poses[first_after].pose[0] + 0.05  # pushed again after
    stats = {m.participant_id: m.as_dict() for m in messages if isinstance(m, ProcessStats)}
    assert stats["simulator"]["readmitted_nodes"] >= 1


def test_a_recorder_killed_mid_run_keeps_its_log_up_to_the_kill_and_the_run_goes_on(team: TeamRun) -> None:
    scenario = write_scenario(team.tmp / "wire.toml", duration=4.0)
    out = team.tmp / "results"
    team.simulator(scenario, "--expect", "coordinator", "--expect", "recorder")
    _coordinator(team, scenario)
    team.agent("r1", "--start=-1.3,0,0")
    args = (str(scenario), "--out", str(out), "--connect", team.endpoint, "--namespace", team.namespace)
    recorder = team.team.start(ProcessSpec("record", "quadteam.recording.record", args))
    log = out / "run.mcap"
    with RunProgress(team.session_options()) as progress:
        while not (log.exists() and log.stat().st_size > 200_000):  # well into the run
            assert not progress.stalled() and recorder.popen.poll() is None, team.logs()
            time.sleep(0.05)
        recorder.popen.kill()
        size_at_kill = log.stat().st_size
        assert team.team.wait(recorder, 10.0) == -9
        codes = {p.spec.name: progress.wait(p) for p in team.team.processes if p is not recorder}
    assert set(codes.values()) == {0}, team.logs()  # an observer's death does not stop the run
    records = list(read_records(log))  # no summary section: read as a stream, up to the last whole record
    ticks = [m for m in (r.message() for r in records) if isinstance(m, WorldTick)]
    steps = [t.step for t in ticks]
    # every tick put up to the kill, in order: each names the one before
    assert every_tick_put(ticks) and len(steps) > 50
    assert log.stat().st_size == size_at_kill
    record_detection("ticks kept in the killed recorder's log", len(steps), "count")
    metrics = compute_metrics(load_scenario(scenario), records)  # the report, from the cut log alone
    assert metrics.sim_time_s == pytest.approx(steps[-1] * CONTROL_PERIOD_S)
