"""The figures of merit of a run, computed from its recorded log and its scenario.

Tracking errors compare the measured pose of p with the desired trajectory at the same simulated time: the
scenario's, or for a goal the coordinator's plans (:func:`desired_path`), each from when it was made; a goal
run also says whether the object came to rest at the goal in time (``GoalRecord``).
Arrival: how long after the path ends the object is within ``SETTLED_M`` and ``SETTLED_RAD`` of its final
pose for good, and how fast it still moves at the end. Face changes come from the coordinator's log (the face
it assigns each robot); a robot's push ending because it was sent to another face is a change, not a contact
loss, and its transit lasts until it pushes again.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from protocol.geometry import to_world
from protocol.messages import (
    AgentMode,
    AgentStatus,
    ControllerKind,
    CoordinatorLog,
    EventKind,
    Message,
    ObjectState,
    PathPlan,
    ProcessStats,
    WorldEvent,
    WorldTick,
)
from protocol.scenario import GoalSpec, Scenario, TrajectorySpec
from protocol.trajectory import Replanned, Trajectory
from quadteam.recording.recorder import Record, decoded
from quadteam.team.feasibility import GRAVITY_MPS2, loaded_mass_kg
from simulator.touches import OBJECT_SUBJECT, touched_obstacle, touched_part


def strict_json(value: Any) -> Any:
    """``value`` with every NaN or infinity, however deep in dicts, lists and tuples, as None (JSON's null):
    strict JSON has no such numbers, and a reader other than Python's ``json`` refuses them."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: strict_json(v) for key, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    return value


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` to ``path`` as strict JSON (non-finite numbers as null; ``allow_nan=False`` checks)."""
    path.write_text(json.dumps(strict_json(data), indent=2, allow_nan=False) + "\n")


_LOST = (AgentMode.ENGAGE, AgentMode.APPROACH)
"""push to one of these is a contact loss"""


SETTLED_M = 0.03
SETTLED_RAD = 0.03
"""the object has arrived once within these of its final desired pose (m, rad), for good"""


AT_REST_MPS = 0.01
"""p moving slower than this has come to rest (m/s)"""


STEER_SHOWN_RAD = 1e-3
"""a turn of the reference yaw smaller than this is not counted as steering"""


@dataclass(frozen=True, slots=True)
class SteerRecord:
    """A spell of steering by yaw (``coordinator.steering``): the coordinator turned the reference yaw from
    ``start_s`` to ``end_s`` (s of simulated time; None: until the run ended), by up to ``peak_rad``
    (signed: + turns the object counter-clockwise)."""

    start_s: float
    end_s: float | None
    peak_rad: float


@dataclass(frozen=True, slots=True)
class FaceChangeRecord:
    """A robot the coordinator sent from one face to another (s of simulated time)."""

    robot: str
    at_s: float
    from_face: str
    to_face: str
    transit_s: float | None
    """until it pushed on the new face; None if it never did before the run ended"""


@dataclass(frozen=True, slots=True)
class TouchRecord:
    """A robot's body, not its push plate, touching the object (``simulator.touches``; s simulated)."""

    robot: str
    at_s: float
    mode: str
    """the robot's agent mode then, as it last reported it"""
    changing_face: bool
    """whether it was on its way to another face the coordinator sent it to"""
    part: str
    """what touched, as the simulator named it"""


@dataclass(frozen=True, slots=True)
class ObstacleTouch:
    """The object (``who`` is ``object``) or a robot touching an obstacle (``simulator.touches``; s
    simulated)."""

    who: str
    at_s: float
    obstacle: int
    """its index in the scenario's obstacles (0 first)"""


@dataclass(frozen=True, slots=True)
class GoalRecord:
    """How a run with a goal went (``coordinator.goal``): its plans, and whether and when the object got
    there. Errors are from the goal pose; times s of simulated time."""

    pose: tuple[float, float, float]
    tolerance: tuple[float, float]
    time_limit_s: float
    reached: bool
    """within tolerance for good from ``reached_at_s`` on, by the time limit, at rest at the end, and the
    object never touched an obstacle"""
    reached_at_s: float | None
    """when the object came within tolerance for good (None: it did not stay there to the end)"""
    completion_s: float | None
    """from the first plan's first motion to ``reached_at_s``"""
    planned_s: float
    """how long the first plan moves (nan: no plan)"""
    path_length_m: float
    """of the first plan's path of p (nan: no plan)"""
    straight_m: float
    """from the object's first pose to the goal"""
    replans: int
    final_position_error_m: float
    final_yaw_error_rad: float


@dataclass(frozen=True, slots=True)
class RobotRecord:
    """One robot's membership of the team during the run."""

    id: str
    kind: str
    joined_at: float | None
    left_at: float | None


@dataclass(frozen=True, slots=True)
class RunMetrics:
    """What ``metrics.json`` holds."""

    scenario: str
    seed: int
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float
    position_rmse_m: float
    yaw_rmse_rad: float
    final_position_error_m: float
    final_yaw_error_rad: float
    max_position_error_m: float
    contact_losses: int
    falls: int
    missed_deadlines: int
    rejected_messages: int
    robots: list[RobotRecord] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    ticks_per_s: float = 0.0
    command_latency_median_ms: float = math.nan
    """wall time from a tick's publication to a robot's command for it, as the simulator saw it"""
    command_latency_p99_ms: float = math.nan
    late_commands: int = 0
    process_counters: dict[str, dict[str, float]] = field(default_factory=dict)
    """each process's last ProcessStats (rejected messages, safe ticks, injected faults...) by participant"""
    settle_time_s: float | None = None
    """after the path's end, s, until the object is within SETTLED_M and SETTLED_RAD for good (None: never)"""
    final_speed_mps: float = math.nan
    """of p at the end: about 0 when the object has come to rest"""
    face_changes: list[FaceChangeRecord] = field(default_factory=list)
    touches: list[TouchRecord] = field(default_factory=list)
    steering: list[SteerRecord] = field(default_factory=list)
    obstacles: int = 0
    """how many obstacles the course has"""
    obstacle_touches: list[ObstacleTouch] = field(default_factory=list)
    goal: GoalRecord | None = None
    """for a scenario with a goal"""
    mass_estimate_error: float | None = None
    """the adaptive law's (m_hat - m) / m at the end, m the object's mass plus the loads dropped by then;
    None for another controller (:func:`estimate_errors`)"""
    friction_estimate_error: float | None = None
    """its (Psi_hat[0] - mu m g) / (mu m g) at the end"""

    @property
    def obstacle_touches_by(self) -> tuple[int, int]:
        """How many times the object, and the robots, began to touch an obstacle."""
        by_object = sum(t.who == OBJECT_SUBJECT for t in self.obstacle_touches)
        return by_object, len(self.obstacle_touches) - by_object

    @property
    def touches_changing_face(self) -> int:
        """Touches by robots walking round to another face, which should keep clear of the object."""
        return sum(t.changing_face for t in self.touches)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    def lockstep_warning(self) -> str | None:
        """What to tell the user when a lockstep run stepped without an answer it waited for: such a run
        depended on the machine's load and may not repeat; None when it did not."""
        if not (self.missed_deadlines or self.late_commands):
            return None
        return (
            f"{self.missed_deadlines} missed deadlines and {self.late_commands} late commands: the simulator "
            "stepped without answers it waited for, so this run depended on the machine's load and may not "
            "repeat; a longer --deadline keeps a loaded machine in lockstep"
        )


@dataclass(slots=True)
class TrackingSeries:
    """Measured and desired pose of p over time: t (n,), q (n, 3), q_d (n, 3)."""

    t: np.ndarray
    q: np.ndarray
    q_d: np.ndarray

    @property
    def position_error(self) -> np.ndarray:
        return np.linalg.norm(self.q[:, :2] - self.q_d[:, :2], axis=1)  # (n,)

    @property
    def yaw_error(self) -> np.ndarray:
        return np.remainder(self.q[:, 2] - self.q_d[:, 2] + math.pi, 2 * math.pi) - math.pi  # (n,)


def tracking_series(states: list[ObjectState], trajectory: Trajectory) -> TrackingSeries:
    t = np.array([s.sim_time_s for s in states])
    q = np.array([s.pose for s in states]).reshape(-1, 3)
    q_d = np.array([trajectory.sample(ti).q for ti in t]).reshape(-1, 3)
    return TrackingSeries(t, q, q_d)


def desired_path(scenario: Scenario, plans: Sequence[PathPlan]) -> Trajectory:
    """The run's desired trajectory: the scenario's, or for a goal the coordinator's plans, each from when it
    was made (``PathPlan``); a goal run with no plan recorded holds the goal."""
    if scenario.trajectory is not None:
        return Trajectory.from_spec(scenario.trajectory)
    assert scenario.goal is not None
    if not plans:
        pose = scenario.goal.pose
        return Trajectory.from_spec(TrajectorySpec(kind="line", times_s=(0.0, 1.0), points=(pose, pose)))
    return Replanned([(plan.sim_time_s, Trajectory.from_spec(plan.trajectory())) for plan in plans])


def _goal_record(
    goal: GoalSpec,
    states: list[ObjectState],
    plans: list[PathPlan],
    touches: list[ObstacleTouch],
    start: tuple[float, float, float],
    final_speed_mps: float,
) -> GoalRecord:
    """How near ``goal`` the object came and when (``GoalRecord``); ``final_speed_mps``: of p at the end."""
    t = np.array([s.sim_time_s for s in states], float)
    q = np.array([s.pose for s in states], float).reshape(-1, 3)
    off = TrackingSeries(t, q, np.tile(goal.pose, (len(t), 1)))
    off_m, off_rad = off.position_error, np.abs(off.yaw_error)
    reached_at = _inside_since(t, (off_m > goal.tolerance[0]) | (off_rad > goal.tolerance[1]))
    at_rest = final_speed_mps <= AT_REST_MPS
    clean = not any(touch.who == OBJECT_SUBJECT for touch in touches)
    first = plans[0] if plans else None
    return GoalRecord(
        pose=goal.pose,
        tolerance=goal.tolerance,
        time_limit_s=goal.time_limit_s,
        reached=reached_at is not None and reached_at <= goal.time_limit_s and at_rest and clean,
        reached_at_s=reached_at,
        completion_s=reached_at - first.times_s[0] if reached_at is not None and first else None,
        planned_s=first.times_s[-1] - first.times_s[0] if first else math.nan,
        path_length_m=first.length_m if first else math.nan,
        straight_m=math.hypot(goal.pose[0] - start[0], goal.pose[1] - start[1]),
        replans=max(0, len(plans) - 1),
        final_position_error_m=float(off_m[-1]) if len(t) else math.nan,
        final_yaw_error_rad=float(off_rad[-1]) if len(t) else math.nan,
    )


def compute_metrics(
    scenario: Scenario, records: Iterable[Record], wall_time_s: float | None = None
) -> RunMetrics:
    """Metrics of a run from its records (undecodable records are skipped: the log keeps them raw)."""
    return metrics_of(scenario, decoded(records), wall_time_s)


def metrics_of(
    scenario: Scenario, messages: Iterable[Message], wall_time_s: float | None = None
) -> RunMetrics:
    """Metrics of a run from its decoded messages, in the log's order (:func:`compute_metrics`)."""
    states: list[ObjectState] = []
    last_tick: WorldTick | None = None
    stats: dict[str, ProcessStats] = {}
    events: list[WorldEvent] = []
    modes: dict[str, str] = {}
    fallen: dict[str, bool] = {}
    faces = _FaceBook()
    steering: list[SteerRecord] = []
    touches: list[TouchRecord] = []
    bumps: list[ObstacleTouch] = []
    plans: list[PathPlan] = []
    last_log: CoordinatorLog | None = None
    contact_losses = falls = 0
    for message in messages:
        if isinstance(message, ObjectState):
            states.append(message)
        elif isinstance(message, WorldTick):
            last_tick = message
        elif isinstance(message, ProcessStats):
            stats[message.participant_id] = message
        elif isinstance(message, WorldEvent):
            events.append(message)
            if message.kind == EventKind.ROBOT_TOUCHED:
                robot = message.subject
                touches.append(TouchRecord(robot, message.sim_time_s, modes.get(robot, AgentMode.IDLE),
                                           faces.changing(robot), touched_part(message.detail)))  # fmt: skip
            elif message.kind == EventKind.OBSTACLE_TOUCHED:
                bumps.append(
                    ObstacleTouch(message.subject, message.sim_time_s, touched_obstacle(message.detail))
                )
        elif isinstance(message, CoordinatorLog):
            last_log = message
            faces.on_log(message)
            _on_steer(steering, message)
        elif isinstance(message, PathPlan):
            plans.append(message)
        elif isinstance(message, AgentStatus):
            step_s = last_tick.sim_time_s / last_tick.step if last_tick and last_tick.step else 0.0
            moving = faces.on_status(message, step_s)
            if modes.get(message.robot_id) == AgentMode.PUSH and message.mode in _LOST and not moving:
                contact_losses += 1
            if message.fallen and not fallen.get(message.robot_id, False):
                falls += 1
            modes[message.robot_id] = message.mode
            fallen[message.robot_id] = message.fallen
    mass_error, friction_error = estimate_errors(scenario, states[-1], last_log) if states else (None, None)
    trajectory = desired_path(scenario, plans)
    series = tracking_series(states, trajectory)
    final_speed = float(np.hypot(*states[-1].velocity[:2])) if states else math.nan
    pos, yaw = series.position_error, series.yaw_error
    sim_stats = stats["simulator"].as_dict() if "simulator" in stats else {}
    ends = [e.sim_time_s for e in events if e.kind == EventKind.RUN_END]
    # the run ends one control period after its last tick; a run that was cut short has no run_end
    sim_time = ends[-1] if ends else (last_tick.sim_time_s if last_tick else 0.0)
    wall = sim_stats.get("wall_time_s", wall_time_s or 0.0)
    return RunMetrics(
        scenario=scenario.name,
        seed=scenario.seed,
        sim_time_s=sim_time,
        wall_time_s=wall,
        real_time_factor=sim_stats.get("real_time_factor", sim_time / wall if wall else 0.0),
        position_rmse_m=_rms(pos),
        yaw_rmse_rad=_rms(yaw),
        final_position_error_m=float(pos[-1]) if len(pos) else math.nan,
        final_yaw_error_rad=float(abs(yaw[-1])) if len(yaw) else math.nan,
        max_position_error_m=float(pos.max()) if len(pos) else math.nan,
        contact_losses=contact_losses,
        falls=falls,
        missed_deadlines=int(sim_stats.get("missed_deadlines", 0)),
        rejected_messages=int(sum(s.as_dict().get("rejected_messages", 0) for s in stats.values())),
        robots=_robots(events),
        events=[
            {"t": e.sim_time_s, "kind": e.kind, "subject": e.subject, "detail": e.detail}
            for e in events
            if e.kind not in (EventKind.DEADLINE_MISSED,)
        ],
        ticks_per_s=sim_stats.get("ticks_per_s", 0.0),
        command_latency_median_ms=sim_stats.get("command_latency_median_ms", math.nan),
        command_latency_p99_ms=sim_stats.get("command_latency_p99_ms", math.nan),
        late_commands=int(sim_stats.get("late_commands", 0)),
        process_counters={pid: s.as_dict() for pid, s in sorted(stats.items())},
        settle_time_s=_settle_time(series, trajectory.end_s),
        final_speed_mps=final_speed,
        face_changes=faces.changes,
        touches=touches,
        steering=steering,
        obstacles=len(scenario.obstacles),
        obstacle_touches=bumps,
        goal=(
            _goal_record(scenario.goal, states, plans, bumps, scenario.object.initial_pose, final_speed)
            if scenario.goal is not None
            else None
        ),
        mass_estimate_error=mass_error,
        friction_estimate_error=friction_error,
    )


def estimate_errors(
    scenario: Scenario, final: ObjectState, log: CoordinatorLog | None
) -> tuple[float | None, float | None]:
    """The adaptive law's last estimates (``log``) against the truth when the object is at ``final``,
    relative: (m_hat - m) / m, m the object's mass plus the loads dropped by then, and (Psi_hat[0] - mu m g)
    / (mu m g), mu the friction of the patch under its centre of mass (the terrain's friction governs every
    contact on it: simulator/world.py). None for a run without the law. The report reads the ground truth
    from the scenario: it is the judge, not a controller."""
    if log is None or log.controller != ControllerKind.ADAPTIVE:
        return None, None
    mass = loaded_mass_kg(scenario, final.sim_time_s)
    com_body = np.subtract(scenario.object.com_offset, scenario.object.reference_point)
    com = to_world(final.pose, com_body)
    mu = scenario.friction_at(float(com[0]), float(com[1])) or max(p.friction for p in scenario.terrain)
    sliding_n = mu * mass * GRAVITY_MPS2
    return _relative(log.theta_hat[0], mass), _relative(log.psi_hat[0], sliding_n)


def _relative(estimate: float, truth: float) -> float | None:
    value = (estimate - truth) / truth if truth else math.nan
    return value if math.isfinite(value) else None


def _settle_time(series: TrackingSeries, end_s: float) -> float | None:
    """How long after ``end_s`` the errors fall within SETTLED_M and SETTLED_RAD for good, s; None if they
    never do (or the run ended before the path)."""
    outside = (series.position_error > SETTLED_M) | (np.abs(series.yaw_error) > SETTLED_RAD)
    since = _inside_since(series.t, outside)
    if since is None or series.t[-1] < end_s:
        return None
    return max(0.0, since - end_s)


def _inside_since(t: np.ndarray, outside: np.ndarray) -> float | None:
    """From when (s) ``outside`` (n,) stays False to the end, at times ``t`` (n,); None if its last is True
    (or it has none)."""
    if not len(outside) or outside[-1]:
        return None
    last_out = np.flatnonzero(outside)
    return float(t[last_out[-1] + 1] if len(last_out) else t[0])


def _on_steer(spells: list[SteerRecord], log: CoordinatorLog) -> None:
    """Open, extend or close the last of ``spells`` with ``log``'s turn of the reference yaw."""
    open_spell = bool(spells) and spells[-1].end_s is None
    if abs(log.steer_rad) > STEER_SHOWN_RAD:
        if not open_spell:
            spells.append(SteerRecord(log.sim_time_s, None, log.steer_rad))
        elif abs(log.steer_rad) > abs(spells[-1].peak_rad):
            spells[-1] = replace(spells[-1], peak_rad=log.steer_rad)
    elif open_spell:
        spells[-1] = replace(spells[-1], end_s=log.sim_time_s)


class _FaceBook:
    """Each robot's face as the coordinator assigns it, its changes, and who is walking to a new face."""

    def __init__(self) -> None:
        self.face: dict[str, str] = {}
        self._changes: list[FaceChangeRecord] = []
        self._moving: dict[str, int] = {}
        """robots sent to another face that have not pushed there yet: the index of their change"""
        self._left: set[str] = set()
        """of those, the ones whose agent has left its push since"""

    def on_log(self, log: CoordinatorLog) -> None:
        for robot, face in zip(log.robots, log.faces, strict=True):
            old = self.face.get(robot)
            if old is not None and face != old:
                self._moving[robot] = len(self._changes)
                self._changes.append(FaceChangeRecord(robot, log.sim_time_s, old, face, None))
                self._left.discard(robot)
            self.face[robot] = face

    def on_status(self, status: AgentStatus, step_s: float) -> bool:
        """Whether ``status``'s robot is on its way to another face (its push ended for that); ``step_s``:
        the control period."""
        index = self._moving.get(status.robot_id)
        if index is None:
            return False
        if status.mode != AgentMode.PUSH:
            self._left.add(status.robot_id)
        elif status.robot_id in self._left:
            change = self._changes[index]
            self._changes[index] = replace(change, transit_s=status.step * step_s - change.at_s)
            del self._moving[status.robot_id]
        return True

    def changing(self, robot: str) -> bool:
        """Whether ``robot`` has been sent to another face and has not pushed there yet."""
        return robot in self._moving

    @property
    def changes(self) -> list[FaceChangeRecord]:
        return list(self._changes)


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2))) if len(values) else math.nan


def _robots(events: list[WorldEvent]) -> list[RobotRecord]:
    joined: dict[str, tuple[str, float]] = {}
    left: dict[str, float] = {}
    for e in events:
        if e.kind == EventKind.ROBOT_JOINED and e.subject not in joined:
            joined[e.subject] = (e.detail.split(" ", 1)[0], e.sim_time_s)
        elif e.kind == EventKind.ROBOT_LEFT:
            left[e.subject] = e.sim_time_s
    return [RobotRecord(rid, kind, t, left.get(rid)) for rid, (kind, t) in joined.items()]
