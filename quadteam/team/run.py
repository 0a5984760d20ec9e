"""``quadteam run``: start a scenario's team, record it, stop it, and write its report.

Processes: one simulator, one agent per scenario robot (agents that join later are started at once and ask to
be spawned at their ``join_at``). The launcher records the namespace to ``DIR/run.mcap``, keeps the scenario's
text in ``DIR/scenario.toml`` and writes the report (``metrics.json``, ``summary.md``, plots: see
:mod:`quadteam.report.summary`); each process's stderr goes to ``DIR/logs/<name>.log``.
"""

from __future__ import annotations

import importlib
import logging
import math
import os
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from datetime import datetime
from pathlib import Path

import zenoh

from coordinator.planner import ALLOCATORS, CONTROLLERS
from protocol.errors import FieldError
from protocol.keys import COORDINATOR_ID, RECORDER_ID, VIEWER_ID, Keys
from protocol.messages import Message, ObjectState
from protocol.robot_kind import Kind
from protocol.scenario import RobotSpec, Scenario
from protocol.schema import UNPLACED
from protocol.session import SessionOptions, open_session
from protocol.trajectory import Trajectory
from quadteam.recording.recorder import LogError, Recorder
from quadteam.report.metrics import RunMetrics
from quadteam.report.runs import point_latest
from quadteam.report.summary import save_scenario, write_report
from quadteam.team.feasibility import check_team_fits, push_direction_warnings
from quadteam.team.launcher import ProcessSpec, Team, free_tcp_port
from quadteam.team.supervision import Supervisor
from robot_agent.kinds import KIND_NAMES, kind_figures
from simulator.lockstep import DEFAULT_LOCKSTEP, Lockstep

log = logging.getLogger("quadteam")

DEFAULT_KIND = Kind.A1
"""the robot kind of a run whose scenario names none and whose options name none"""


class RunFailed(Exception):
    """A process of the team failed, or the run had no team; the message names it and why."""


class RunInterrupted(Exception):
    """A stop signal ended a run, or a batch of runs (a sweep, a comparison), before its end; the report
    covers what was recorded, or the runs that finished. The message names the folder."""


VIEW_EXTRA_HINT = "pip install 'quadteam[view]'"


def check_view_extra() -> None:
    """FieldError (one line: how to install it) when the live view's extra (foxglove-sdk) is missing: the
    team would otherwise start and wait for a viewer that dies at its first import."""
    try:
        importlib.import_module("foxglove")
    except ImportError as exc:
        raise FieldError("--view", f"needs the view extra ({exc}): {VIEW_EXTRA_HINT}") from None


GONE_NOTICE_S = 0.3
"""how long the launcher holds a dead participant's token before undeclaring it (``GoneNotice``)"""
GONE_RETELL_S = 2.0
"""until the run starts, the launcher says again this often that a participant is gone: the simulator may
not have been listening the first time"""


class GoneNotice:
    """Tells the team, through liveliness, that a process the launcher started has died.

    The simulator does not wait for a participant whose token appeared and went (``simulator.startup``),
    but one that died before declaring its token (killed during its imports, a view that failed to start)
    would be waited for a whole grace. The launcher knows it died: it declares that participant's token and
    undeclares it, which the simulator reads as the participant gone; again every ``GONE_RETELL_S`` until
    the run starts, as the simulator may not have been listening yet.
    """

    def __init__(self, session: zenoh.Session, keys: Keys, supervisor: Supervisor) -> None:
        self.session = session
        self.keys = keys
        self.supervisor = supervisor
        self._told: dict[str, float] = {}  # process name -> when last told

    def tell(self, started: bool) -> None:
        now = time.monotonic()
        for departure in self.supervisor.departures:
            last = self._told.get(departure.name)
            if last is not None and (started or now - last < GONE_RETELL_S):
                continue
            self._told[departure.name] = now
            if departure.name.startswith("agent-"):
                key = self.keys.robot_alive(departure.name.removeprefix("agent-"))
            elif departure.name == "view":
                key = self.keys.observer_alive(VIEWER_ID)
            else:
                continue
            token = self.session.liveliness().declare_token(key)
            time.sleep(GONE_NOTICE_S)  # undeclared at once, the token is never seen to appear
            token.undeclare()


def agent_failures(team: Team) -> dict[str, str]:
    """Why each agent process of ``team`` that failed did, by robot id: killed by a signal, or its exit code
    and the last error it logged."""
    why = {}
    for p in team.processes:
        code = p.popen.poll()
        if not p.spec.name.startswith("agent-") or code in (None, 0):
            continue
        if code < 0:
            reason = f"its agent was killed by {signal.Signals(-code).name}"
        else:
            errors = [line for line in p.tail(40).splitlines() if " ERROR " in line]
            last = errors[-1].split(" ERROR ", 1)[1] if errors else "see its log"
            reason = f"its agent exited with code {code}: {last}"
        why[p.spec.name.removeprefix("agent-")] = reason
    return why


@dataclass(frozen=True, slots=True)
class RunOptions:
    """Options of one run (the flags of ``quadteam run``)."""

    robots: str | None = None
    """the robot kind of every agent; None: the scenario's ``robot_kind``, else ``DEFAULT_KIND``"""
    out_dir: Path | None = None
    realtime: bool = False
    lockstep: Lockstep = DEFAULT_LOCKSTEP
    """the order of a lockstep tick (``simulator.lockstep``): pipelined, or strict with no actuation delay"""
    namespace: str = "quadteam"
    log_level: str = "info"
    deadline_s: float = 2.0
    controller: str = "adaptive"
    allocator: str = "qp"
    face_changes: bool = True
    """the coordinator may send robots to another face (``coordinator.faces``)"""
    steering: bool = True
    """the coordinator may turn the object toward its path (``coordinator.steering``)"""
    coordinator: bool = True
    """False runs the simulator and agents only (a test or a user then plays the coordinator)"""
    progress: bool = True
    video: bool = False
    """the simulator renders ``DIR/video.mp4`` (see simulator/video.py)"""
    plots: bool = True
    """the report's PNG plots (False: metrics and summary only)"""
    view_port: int | None = None
    """serve the live Foxglove view (``quadteam view``) on this port of 127.0.0.1 beside the team"""

    def __post_init__(self) -> None:
        if self.robots is not None and self.robots not in KIND_NAMES:
            raise FieldError("robots", f"must be one of {list(KIND_NAMES)}, got {self.robots!r}")
        if self.controller not in CONTROLLERS:
            raise FieldError("controller", f"must be one of {list(CONTROLLERS)}, got {self.controller!r}")
        if self.allocator not in ALLOCATORS:
            raise FieldError("allocator", f"must be one of {list(ALLOCATORS)}, got {self.allocator!r}")
        if not isinstance(self.lockstep, Lockstep):
            choices = [m.value for m in Lockstep]
            raise FieldError("lockstep", f"must be one of {choices}, got {self.lockstep!r}")
        if self.view_port is not None and not 0 <= self.view_port <= 65535:
            raise FieldError("view", f"the port must be in 0..65535, got {self.view_port}")
        Keys(self.namespace)


def team_kind(scenario: Scenario, robots: str | None) -> Kind:
    """The kind of a run's robots: ``robots`` (a ``--robot`` flag) if given, else the scenario's own."""
    if robots is not None:
        return Kind(robots)
    return scenario.robot_kind or DEFAULT_KIND


def default_out_dir(scenario: Scenario) -> Path:
    return Path("runs") / f"{scenario.name}-{datetime.now():%Y%m%d-%H%M%S}"


def team_processes(
    scenario: Scenario, source: str, options: RunOptions, endpoint: str, video: Path | None = None
) -> list[ProcessSpec]:
    """The processes of ``scenario``'s team: the simulator listening on ``endpoint`` (rendering ``video``
    when given), agents connecting. ``source``: the scenario file the simulator, coordinator and view read,
    which says ``scenario`` (its seed and duration too)."""
    common = f"--namespace={options.namespace} --log-level={options.log_level}".split()
    sim = [source, f"--listen={endpoint}", f"--deadline={options.deadline_s}", f"--expect={RECORDER_ID}",
           *common]  # fmt: skip
    if options.realtime:
        sim.append("--realtime")
    else:
        sim.append(f"--lockstep={options.lockstep}")
    if video is not None:
        sim.append(f"--video={video}")
    specs = [ProcessSpec("simulator", "simulator", tuple(sim))]
    if options.coordinator:
        sim.append(f"--expect={COORDINATOR_ID}")
        specs[0] = ProcessSpec("simulator", "simulator", tuple(sim))
        coordinator = [source, f"--controller={options.controller}", f"--allocator={options.allocator}",
                       f"--face-changes={'on' if options.face_changes else 'off'}",
                       f"--steering={'on' if options.steering else 'off'}", f"--connect={endpoint}",
                       *common]  # fmt: skip
        if scenario.goal is not None:  # the way to it keeps a robot's depth from the obstacles
            coordinator.append(f"--path-room={kind_figures(team_kind(scenario, options.robots)).length_m}")
        specs.append(ProcessSpec("coordinator", "coordinator", tuple(coordinator)))
    if options.view_port is not None:  # waited for at start like the recorder, so it sees the whole run
        sim.append(f"--expect={VIEWER_ID}")
        specs[0] = ProcessSpec("simulator", "simulator", tuple(sim))
        view = (source, f"--port={options.view_port}", f"--id={VIEWER_ID}", f"--connect={endpoint}", *common)
        specs.append(ProcessSpec("view", "quadteam.view.live", view))
    specs.extend(agent_process(robot, options, endpoint) for robot in scenario.robots)
    return specs


def agent_process(robot: RobotSpec, options: RunOptions, endpoint: str) -> ProcessSpec:
    """The agent process of one scenario robot, connecting to ``endpoint`` (also for robots added later)."""
    common = f"--namespace={options.namespace} --log-level={options.log_level}".split()
    x, y, yaw = robot.start
    # a robot without a face names none: the coordinator places it
    place = [f"--face={robot.face}", f"--offset={robot.offset_m}"] if robot.face != UNPLACED else []
    agent = [f"--id={robot.id}", f"--robot={options.robots}", *place, f"--start={x},{y},{yaw}",
             f"--join-at={robot.join_at_s}", f"--connect={endpoint}", *common]  # fmt: skip
    if robot.leave_at_s is not None:
        agent.append(f"--leave-at={robot.leave_at_s}")
    return ProcessSpec(f"agent-{robot.id}", "robot_agent", tuple(agent))


class Progress:
    """A one-line progress report: simulated time, real-time factor and the current position error."""

    def __init__(self, scenario: Scenario, enabled: bool) -> None:
        self.duration_s = scenario.duration_s
        # a goal's way is the coordinator's to plan: the line shows how far the object is from the goal
        spec, goal = scenario.trajectory, scenario.goal
        self.trajectory = Trajectory.from_spec(spec) if spec is not None else None
        self.goal = goal.pose if goal is not None else None
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.sim_time_s = 0.0
        self.error_m = math.nan
        self._wall0: float | None = None
        self._last = 0.0
        self._printed: tuple[ObjectState, float] | None = None
        self._has_printed = False
        self._width = 0
        """the length of the line on the terminal: a shorter one is padded to cover its tail"""
        self._newest: ObjectState | None = None

    @property
    def started(self) -> bool:
        """Whether the run has begun (its first object state has come)."""
        return self._wall0 is not None

    def on_message(self, _key: str, message: Message) -> None:
        if isinstance(message, ObjectState):
            if self._wall0 is None:
                self._wall0 = time.monotonic()
            self._newest = message  # the error is worked out when shown, not at every tick

    def show(self, final: bool = False) -> None:
        now = time.monotonic()
        if not self.enabled or (now - self._last < (0.5 if self.tty else 5.0) and not final):
            return
        self._last = now
        if (state := self._newest) is not None:
            self.sim_time_s = state.sim_time_s
            q_d = self.goal if self.trajectory is None else self.trajectory.sample(state.sim_time_s).q
            self.error_m = math.hypot(state.pose[0] - q_d[0], state.pose[1] - q_d[1])
        wall = now - self._wall0 if self._wall0 is not None else 0.0
        rtf = self.sim_time_s / wall if wall > 0 else 0.0
        frac = min(1.0, self.sim_time_s / self.duration_s)
        bar = "#" * round(20 * frac) + "-" * (20 - round(20 * frac))
        if self._newest is None:  # the simulator waits for the team: say so rather than print a NaN
            line = (
                f"[{bar}] waiting for the simulator to start the run (robots spawning, coordinator joining)"
            )
        else:
            line = (
                f"[{bar}] {self.sim_time_s:6.2f}/{self.duration_s:.1f} s  RTF {rtf:4.2f}  "
                f"{'position error' if self.goal is None else 'to the goal'} {self.error_m:6.3f} m"
            )
        shown = (self._newest, round(self.error_m, 3)) if self._newest is not None else None
        if not self.tty and self._has_printed and shown == self._printed and (final or shown is None):
            return  # the same state (or the same wait) is already out: do not print it twice
        self._printed, self._has_printed = shown, True
        if self.tty:
            padded = line.ljust(self._width)
            self._width = 0 if final else len(line)
            sys.stderr.write("\r" + padded + ("\n" if final else ""))
        else:
            sys.stderr.write(line + "\n")
        sys.stderr.flush()


def run_scenario(
    scenario: Scenario, source: str, options: RunOptions, cuts: Sequence[str] = ()
) -> tuple[RunMetrics, Path]:
    """Run ``scenario`` (loaded from ``source``, a path or built-in name) with its team; raise RunFailed.
    ``cuts``: what a shorter duration left out of the source (kept in the run folder's scenario.toml).

    ScenarioError (before any process starts) when the robots of its kind (``team_kind``) cannot fit on their
    faces.
    """
    if options.view_port is not None:
        check_view_extra()
    options = replace(options, robots=team_kind(scenario, options.robots).value)
    figures = kind_figures(options.robots)
    check_team_fits(scenario, figures.width_m, figures.length_m)
    for warning in push_direction_warnings(scenario, figures.width_m):
        log.warning("%s", warning)
    out = options.out_dir or default_out_dir(scenario)
    out.mkdir(parents=True, exist_ok=True)
    if options.out_dir is None:
        point_latest(out)
    # the children start on the scenario that runs, not on its source with the overrides again
    source = str(save_scenario(out, scenario, source, cuts))
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    team = Team(out / "logs")
    video = out / "video.mp4" if options.video else None
    session = recorder = token = supervisor = None
    interrupted, failure = False, None
    # from the first child on, a stop signal (KeyboardInterrupt) must reach the finally that stops the team
    try:
        for spec in team_processes(scenario, source, options, endpoint, video):
            # MuJoCo picks its OpenGL backend when imported: offscreen rendering needs EGL from the start
            egl = video and spec.name == "simulator"
            team.start(spec, {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")} if egl else None)
        simulator = team.processes[0]
        # Zenoh opens only now, after every child is started
        session = open_session(SessionOptions(connect=(endpoint,), namespace=options.namespace))
        progress = Progress(scenario, options.progress)
        keys = Keys(options.namespace)
        recorder = Recorder(session, keys, out / "run.mcap", progress.on_message, watched=("object/state",))
        token = session.liveliness().declare_token(keys.observer_alive(RECORDER_ID))
        wall0 = time.monotonic()
        supervisor = Supervisor(team)
        notice = GoneNotice(session, keys, supervisor)

        def every() -> None:
            notice.tell(started=progress.started)
            progress.show()

        failure = supervisor.watch(simulator, every)
        if failure is None:
            for p in team.processes[1:]:  # agents end on their own when the run ends; the view is stopped
                if p.spec.name != "view":
                    team.wait(p, timeout_s=10.0)
            if (bad := supervisor.fatal()) is not None:
                failure = supervisor.failure(bad)
        progress.show(final=True)
    except KeyboardInterrupt:  # SIGINT, or SIGTERM (interrupt_on_stop_signal): stop, then report
        interrupted, failure = True, None
    finally:
        team.stop()
        if token is not None:
            token.undeclare()
        if recorder is not None:
            recorder.close()
        if session is not None:
            session.close()
    stopped_early = RunInterrupted(f"the team was stopped before the run began; its logs: {out}/logs")
    if supervisor is None:  # stopped while the team was starting: nothing was recorded
        raise stopped_early
    if failure is not None:
        raise RunFailed(failure)
    why = agent_failures(team)
    try:
        report = write_report(out, scenario, time.monotonic() - wall0, options.plots, why, interrupted)
    except LogError:  # stopped before anything was recorded
        if interrupted:
            raise stopped_early from None
        raise
    supervisor.add_to_metrics(out / "metrics.json")
    if interrupted:
        raise RunInterrupted(f"{report.problems[0]}; partial report: {out}/summary.md, log: {out}/run.mcap")
    if report.failed:
        failed = next(p for p in report.problems if p.startswith("failed"))
        raise RunFailed(f"{failed.removeprefix('failed: ')}; report: {out}/summary.md")
    if not options.realtime and (warning := report.metrics.lockstep_warning()) is not None:
        log.warning("%s", warning)
    return report.metrics, out
