"""Every message that crosses a process boundary, as a frozen, validated dataclass.

Frames: "world" is the simulator's inertial frame (z up). The object's planar state is measured at its
reference point p (the paper's q = [x_p, y_p, theta]). "Body" vectors of the object are in the object's frame
with p as origin. Joint vectors follow the order of the robot's hinge/slide joints in its own MJCF.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from itertools import pairwise
from typing import Annotated, ClassVar

from protocol.errors import FieldError
from protocol.obstacles import Obstacle, ObstacleShape
from protocol.scenario import TrajectorySpec
from protocol.schema import (
    FACES,
    PARTICIPANT_ID,
    ROBOT_ID,
    UNPLACED,
    Bool,
    Choice,
    Float,
    Floats,
    Int,
    Ints,
    Items,
    Record,
    Str,
    Strs,
)

SCHEMA_VERSION = 10
"""10: a participant still working on its answer to a tick says so (``Working``)"""

Step = Annotated[int, Int(0)]
TimeS = Annotated[float, Float(0.0)]
RobotId = Annotated[str, ROBOT_ID]
Vec2 = Annotated[tuple[float, ...], Floats(2)]
Vec3 = Annotated[tuple[float, ...], Floats(3)]
JointVec = Annotated[tuple[float, ...], Floats(min_n=1, max_n=32)]

MAX_MJCF_CHARS = 2_000_000
MAX_OBSTACLES = 64


class Message(Record):
    """A top-level message: has a wire ``KIND`` and a per-kind payload size limit in bytes."""

    __slots__ = ()
    KIND: ClassVar[str]
    MAX_BYTES: ClassVar[int] = 64 * 1024


@dataclass(frozen=True, slots=True)
class WorldTick(Message):
    """The simulator's clock, put at every tick someone answers (a robot, a planner) and at 100 Hz for those
    who watch: after the object's state of that step and before the robot states.

    ``allocation_step`` is the step stamp of the newest allocation a barrier participant had published when
    it answered the previous tick (-1: none yet). An agent acts on exactly that allocation, waiting for it if
    it has not arrived, which keeps lockstep runs deterministic whatever the network's timing.

    ``reporting``: the robots that answer this tick with their AgentStatus as well as their command. A robot
    reports at the last tick it answers before each plan (the coordinator plans from the newest reports) and
    before each 100 Hz sample of those who watch (``simulator.barrier.reports_due``); in real time every
    robot is listed and the agent reports at the coordinator's rate. An agent also reports whenever its mode
    changes, so no transition is missed in between.
    """

    KIND = "world_tick"
    step: Step
    previous_step: Annotated[int, Int(-1)]
    """the step of the tick put before this one (-1: none), so that a reader can tell that it missed none"""
    sim_time_s: TimeS
    allocation_step: Annotated[int, Int(-1)]
    robots: Annotated[tuple[str, ...], Strs(ROBOT_ID, max_n=64)]
    """the robots in the lockstep barrier that missed no deadline since their last answer (so the reports
    they were asked for exist); each due at this tick answers it with a command"""
    reporting: Annotated[tuple[str, ...], Strs(ROBOT_ID, max_n=64)]


@dataclass(frozen=True, slots=True)
class PlanTick(Message):
    """A tick a planner (the coordinator) answers, with everything it plans from: put after the tick's states,
    only on the ticks a planner in the barrier is due to answer (and at 100 Hz in real time), so that a
    planner running at 100 Hz is woken at 100 Hz, not at every control tick.

    ``step``, ``allocation_step`` and ``robots`` are the WorldTick's; ``pose`` and ``velocity`` the object's
    state of this step (its ObjectState's). ``reported``: the robots asked for a report (AgentStatus) at the
    last tick each answered before this one, among the ones it lists: those the plan waits for;
    ``report_steps``: the step of each one's report (a robot at 250 Hz answers every other tick).
    """

    KIND = "plan_tick"
    step: Step
    sim_time_s: TimeS
    allocation_step: Annotated[int, Int(-1)]
    robots: Annotated[tuple[str, ...], Strs(ROBOT_ID, max_n=64)]
    reported: Annotated[tuple[str, ...], Strs(ROBOT_ID, max_n=64)]
    report_steps: Annotated[tuple[int, ...], Ints(Int(0), max_n=64)]
    pose: Vec3
    """the object's [x_p (m), y_p (m), yaw (rad)] at this step"""
    velocity: Vec3
    """[xd_p (m/s), yd_p (m/s), yaw rate (rad/s)] of the point p at this step"""

    def _check(self, path: str) -> None:
        if len(self.report_steps) != len(self.reported):
            got = len(self.report_steps)
            want = len(self.reported)
            raise FieldError(f"{path}.report_steps", f"expected {want} steps like reported, got {got}")
        for i, step in enumerate(self.report_steps):
            if step >= self.step:
                raise FieldError(f"{path}.report_steps[{i}]", f"must be before step {self.step}, got {step}")

    def object_state(self) -> ObjectState:
        """The object's state this tick carries."""
        return ObjectState(step=self.step, sim_time_s=self.sim_time_s, pose=self.pose, velocity=self.velocity)


@dataclass(frozen=True, slots=True)
class ObjectState(Message):
    """The object's planar state at the reference point p, world frame (a motion-capture reading)."""

    KIND = "object_state"
    step: Step
    sim_time_s: TimeS
    pose: Vec3
    """[x_p (m), y_p (m), yaw (rad)]"""
    velocity: Vec3
    """[xd_p (m/s), yd_p (m/s), yaw rate (rad/s)]: the velocity of the point p itself."""


@dataclass(frozen=True, slots=True)
class RobotState(Message):
    """What a robot's sensors report each control tick, like Unitree's LowState plus the push plate."""

    KIND = "robot_state"
    robot_id: RobotId
    step: Step
    sim_time_s: TimeS
    base_position: Vec3
    """world frame, m"""
    base_quat: Annotated[tuple[float, ...], Floats(4)]
    """orientation (w, x, y, z), body to world"""
    base_lin_vel: Vec3
    """world frame, m/s"""
    base_ang_vel: Vec3
    """body frame, rad/s (what a gyroscope reads)"""
    joint_q: JointVec
    joint_dq: JointVec
    joint_tau: JointVec
    """the torque or force each motor applied in the last physics step, N m or N"""
    foot_force: Annotated[tuple[float, ...], Floats(min_n=0, max_n=8)]
    """normal contact force on each foot geom (named foot*), N, in the robot's foot order"""
    plate_force: Vec3
    """net contact force on the push plate (geoms named push_plate*), world frame, N"""

    def _check(self, path: str) -> None:
        n = len(self.joint_q)
        for name in ("joint_dq", "joint_tau"):
            if len(getattr(self, name)) != n:
                raise FieldError(
                    f"{path}.{name}", f"expected {n} numbers like joint_q, got {len(getattr(self, name))}"
                )


@dataclass(frozen=True, slots=True)
class RobotCommand(Message):
    """A motor command like Unitree's LowCmd; the motor applies tau + kp (q - q_meas) + kd (dq - dq_meas).

    ``step`` is the control tick it answers (the lockstep barrier waits for it); ``next_step`` the next one
    it answers: its motors hold this command until then, as a robot's motor boards hold the last command of
    a controller slower than they are, and the simulator puts its state only on the ticks it answers (a
    robot's control rate is its kind's, ``robot_agent.behaviour.RobotKind.control_rate_hz``). ``mac``
    authenticates it:
    HMAC-SHA256 over the other fields, keyed by the secret the simulator handed to the session that spawned
    the robot (``protocol/command_mac.py``). The secret itself never travels in a command.
    """

    KIND = "robot_command"
    robot_id: RobotId
    step: Step
    next_step: Step
    mac: Annotated[str, Str(max_len=64, pattern=r"[0-9a-f]{64}")]
    """HMAC-SHA256 of ``protocol.command_mac.signed_bytes``, 64 lower-case hex digits"""
    q: JointVec
    dq: JointVec
    kp: JointVec
    kd: JointVec
    tau: JointVec

    def _check(self, path: str) -> None:
        if self.next_step <= self.step:
            raise FieldError(f"{path}.next_step", f"must be after step {self.step}, got {self.next_step}")
        n = len(self.q)
        for name in ("dq", "kp", "kd", "tau"):
            if len(getattr(self, name)) != n:
                raise FieldError(
                    f"{path}.{name}", f"expected {n} numbers like q, got {len(getattr(self, name))}"
                )
        for name in ("kp", "kd"):
            for i, gain in enumerate(getattr(self, name)):
                if gain < 0:
                    raise FieldError(f"{path}.{name}[{i}]", f"gain must be >= 0, got {gain}")


@dataclass(frozen=True, slots=True)
class StepDone(Message):
    """A barrier answer from a participant that is not a robot (coordinator, test drivers).

    ``allocation_step``: the step stamp of the newest allocation this participant has published (-1: none).
    ``next_step``: the next tick it will answer; the barrier does not wait for it before then (the
    coordinator answers only the ticks it plans at).
    """

    KIND = "step_done"
    participant_id: Annotated[str, PARTICIPANT_ID]
    step: Step
    allocation_step: Annotated[int, Int(-1)]
    next_step: Step

    def _check(self, path: str) -> None:
        if self.next_step <= self.step:
            raise FieldError(f"{path}.next_step", f"must be after step {self.step}, got {self.next_step}")


@dataclass(frozen=True, slots=True)
class Working(Message):
    """A barrier participant still computing its answer to ``step`` (the coordinator planning a new way to
    the goal), put every ``WORKING_PERIOD_S`` of wall time while it does (``protocol.working``): the
    simulator's deadline for that tick runs from the newest one (``simulator.barrier.TickDeadline``). A hung
    process puts none, and misses the deadline as before."""

    KIND = "working"
    participant_id: Annotated[str, PARTICIPANT_ID]
    step: Step


@dataclass(frozen=True, slots=True)
class RobotAllocation(Record):
    """One robot's share of the object wrench (paper eq. 20), in the object's body frame about p."""

    robot_id: RobotId
    active: Annotated[bool, Bool()]
    face: Annotated[str, Str(max_len=2, choices=FACES)]
    force_n: Annotated[float, Float(0.0, 10_000.0)]
    """push force magnitude F_r,i >= 0"""
    direction_body: Vec2
    """unit push direction n_r,i (into the object), object frame"""
    contact_point_body: Vec2
    """r_i = r_i0 + d_i t_i, object frame, relative to p, m"""
    contact_offset_m: Annotated[float, Float(-100.0, 100.0)]
    """d_i: offset along the face from the robot's nominal point r_i0, m"""

    def _check(self, path: str) -> None:
        norm = math.hypot(*self.direction_body)  # no overflow on a huge component: it is refused below
        if abs(norm - 1.0) > 1e-6:
            raise FieldError(f"{path}.direction_body", f"must be a unit vector, norm is {norm:.6g}")
        if not self.active and self.force_n != 0.0:
            raise FieldError(f"{path}.force_n", f"must be 0 for an inactive robot, got {self.force_n}")


@dataclass(frozen=True, slots=True)
class Allocation(Message):
    """The coordinator's distribution of the object wrench over the team, at ``step``."""

    KIND = "allocation"
    step: Step
    sim_time_s: TimeS
    robots: Annotated[tuple[RobotAllocation, ...], Items(RobotAllocation, max_n=64)]

    def _check(self, path: str) -> None:
        ids = [r.robot_id for r in self.robots]
        for i, rid in enumerate(ids):
            if rid in ids[:i]:
                raise FieldError(f"{path}.robots[{i}].robot_id", f"duplicate robot id {rid!r}")

    def for_robot(self, robot_id: str) -> RobotAllocation | None:
        return next((r for r in self.robots if r.robot_id == robot_id), None)


class AgentMode(StrEnum):
    """What a robot agent is doing (the mode machine of ``robot_agent.modes``, paper section III-D)."""

    IDLE = "idle"
    """no allocation yet, or settling after the spawn: stand still"""
    APPROACH = "approach"
    """going to the pre-contact pose, standoff out from its contact point"""
    ENGAGE = "engage"
    """closing in along the face normal until the plate touches"""
    PUSH = "push"
    """pressing with its allocated force"""
    FALLEN = "fallen"
    """down: motors limp, for good"""


class ControllerKind(StrEnum):
    """Level 1: the object wrench."""

    ADAPTIVE = "adaptive"
    """Slotine and Li's adaptive law (paper eq. 10-16)"""
    PD = "pd"
    """the paper's baseline: -K_D s, no model"""


class AllocatorKind(StrEnum):
    """Level 2: the wrench's split into push forces and contact offsets."""

    QP = "qp"
    """the paper's allocation QP (eq. 17-27)"""
    HEURISTIC = "heuristic"
    """the paper's baseline: offsets from the yaw error (eq. 28)"""


class EventKind(StrEnum):
    """What a WorldEvent reports."""

    STARTED = "started"
    ROBOT_JOINED = "robot_joined"
    ROBOT_LEFT = "robot_left"
    ROBOT_DROPPED = "robot_dropped"
    """a participant taken out of the barrier after missed deadlines (a robot stays, its motors damped)"""
    LOAD_DROPPED = "load_dropped"
    ROBOT_TOUCHED = "robot_touched"
    """a robot's body, not its push plate, began touching the object (``simulator.touches``)"""
    OBSTACLE_TOUCHED = "obstacle_touched"
    """the object (subject ``object``) or a robot began touching an obstacle; the detail names which"""
    DEADLINE_MISSED = "deadline_missed"
    RUN_END = "run_end"


@dataclass(frozen=True, slots=True)
class AgentStatus(Message):
    """A robot agent's report to the coordinator: its behaviour mode and what its push plate senses."""

    KIND = "agent_status"
    robot_id: RobotId
    step: Step
    mode: Annotated[AgentMode, Choice(AgentMode)]
    in_contact: Annotated[bool, Bool()]
    contact_point: Vec2
    """measured contact point, world frame, m (the plate centre when not in contact)"""
    contact_normal: Vec2
    """unit normal of the push, world frame"""
    fallen: Annotated[bool, Bool()]
    face: Annotated[str, Str(max_len=2, choices=(*FACES, UNPLACED))]
    """the face this robot is assigned to; ``UNPLACED`` (empty) when it names none and the coordinator
    places it"""
    nominal_offset_m: Annotated[float, Float(-100.0, 100.0)]
    """its nominal point r_i0 along that face, m from the face centre"""
    force_limit_n: Annotated[float, Float(0.0, 1000.0)]
    """the largest push force this robot can give now (what its drive or its feet's friction allow), N"""
    push_force_n: Annotated[float, Float(0.0, 1000.0)]
    """the press its plate measures along its normal, low-passed (the contact filter's), N: what it gives"""
    width_m: Annotated[float, Float(0.0, 10.0)]
    """its width across the push direction, m: how far its neighbours on the face must keep"""


@dataclass(frozen=True, slots=True)
class SpawnRequest(Message):
    """An agent asks the simulator to add its robot, described by the robot's own MJCF."""

    KIND = "spawn_request"
    MAX_BYTES = MAX_MJCF_CHARS + 4096
    robot_id: RobotId
    kind: Annotated[str, Str(max_len=32, pattern=r"[a-z][a-z0-9_]*")]
    mjcf: Annotated[str, Str(max_len=MAX_MJCF_CHARS)]
    initial_pose: Vec3
    """[x, y, yaw] of the robot's root body in the world"""
    at_step: Step
    """spawn at this control tick (0: as soon as possible); lets a scheduled join be deterministic"""


@dataclass(frozen=True, slots=True)
class SpawnReply(Message):
    """The simulator's answer; on success it carries the command key, which only the requester receives.

    A query's reply goes to the querier alone, so no subscriber (the recorder included) sees the key; a
    refusal carries an empty key.
    """

    KIND = "spawn_reply"
    robot_id: RobotId
    accepted: Annotated[bool, Bool()]
    reason: Annotated[str, Str(max_len=2000)]
    step: Step
    command_key: Annotated[str, Str(max_len=64, pattern=r"(?:[0-9a-f]{64})?")]
    """the secret that keys the robot's command MACs, 64 hex digits (32 bytes); empty on a refusal"""
    joint_names: Annotated[tuple[str, ...], Strs(Str(max_len=128), max_n=32)]
    torque_limits: Annotated[tuple[float, ...], Floats(min_n=0, max_n=32)]


@dataclass(frozen=True, slots=True)
class WorldInfo(Message):
    """What any participant may know of the world: timing and the object's outline (as a camera sees it)."""

    KIND = "world_info"
    step: Step
    physics_dt_s: Annotated[float, Float(1e-5, 0.1)]
    control_period_s: Annotated[float, Float(1e-4, 1.0)]
    lockstep: Annotated[bool, Bool()]
    footprint_about_p: Annotated[tuple[float, ...], Floats(4)]
    """(x_min, x_max, y_min, y_max) of the object's footprint, object frame, p at the origin, m"""
    object_height_m: Annotated[float, Float(0.0, 100.0)]
    object_pose: Vec3
    """where p is at ``step`` (x, y, yaw; m, rad), from the object's state: a plan to the goal starts there"""
    robots: Annotated[tuple[str, ...], Strs(ROBOT_ID, max_n=64)]
    obstacle_shapes: Annotated[
        tuple[str, ...], Strs(Str(max_len=16, choices=tuple(ObstacleShape)), max_n=MAX_OBSTACLES)
    ] = ()
    """the course's obstacles (the map), by shape"""
    obstacle_geometry: Annotated[tuple[float, ...], Floats(min_n=0, max_n=5 * MAX_OBSTACLES)] = ()
    """five numbers per obstacle (``protocol.obstacles.Obstacle.geometry``): centre x, y (m, world), half
    extents x, y (m; a cylinder's radius twice), yaw (rad)"""

    def _check(self, path: str) -> None:
        if len(self.obstacle_geometry) != 5 * len(self.obstacle_shapes):
            raise FieldError(
                f"{path}.obstacle_geometry",
                f"expected 5 numbers per obstacle ({5 * len(self.obstacle_shapes)}), "
                f"got {len(self.obstacle_geometry)}",
            )

    def obstacles(self) -> tuple[Obstacle, ...]:
        """The course's obstacles."""
        return tuple(Obstacle.from_geometry(ObstacleShape(shape), self.obstacle_geometry[5 * i : 5 * i + 5])
                     for i, shape in enumerate(self.obstacle_shapes))  # fmt: skip


@dataclass(frozen=True, slots=True)
class WorldEvent(Message):
    """Something that happened in the world, for everyone's log: a spawn, a departure, a load drop, the end.

    For ``robot_joined`` the detail starts with the robot's kind.
    """

    KIND = "world_event"
    step: Step
    sim_time_s: TimeS
    kind: Annotated[EventKind, Choice(EventKind)]
    subject: Annotated[str, Str(max_len=64)]
    """the robot or participant id, or the load's name; empty when none applies"""
    detail: Annotated[str, Str(max_len=2000)]


@dataclass(frozen=True, slots=True)
class ProcessStats(Message):
    """A process's counters (missed deadlines, rejected messages, ...), published now and then and at exit."""

    KIND = "process_stats"
    participant_id: Annotated[str, PARTICIPANT_ID]
    step: Step
    names: Annotated[tuple[str, ...], Strs(Str(max_len=64, pattern=r"[a-z][a-z0-9_]*"), max_n=64)]
    values: Annotated[tuple[float, ...], Floats(min_n=0, max_n=64)]

    def _check(self, path: str) -> None:
        if len(self.values) != len(self.names):
            raise FieldError(
                f"{path}.values", f"expected {len(self.names)} numbers like names, got {len(self.values)}"
            )

    def as_dict(self) -> dict[str, float]:
        return dict(zip(self.names, self.values, strict=True))


@dataclass(frozen=True, slots=True)
class CoordinatorLog(Message):
    """What the coordinator decided at one of its ticks, for the run's log and reports (world frame)."""

    KIND = "coordinator_log"
    step: Step
    sim_time_s: TimeS
    controller: Annotated[ControllerKind, Choice(ControllerKind)]
    allocator: Annotated[AllocatorKind, Choice(AllocatorKind)]
    desired_pose: Vec3
    """the path's, q_d(t)"""
    steer_rad: Annotated[float, Float(-math.pi, math.pi)]
    """the turn of the reference yaw the law tracks, beyond the path's (``coordinator.steering``; 0: none)"""
    measured_pose: Vec3
    composite_error: Vec3
    """s of eq. 10"""
    adaptation_error: Vec3
    """eps = s - s_delta: the part of s that the allocation's deficit does not explain"""
    wrench: Vec3
    """asked by level 1: [F_x, F_y, M_p]"""
    wrench_achieved: Vec3
    """produced by the allocated forces, rotated back to the world frame"""
    residual: Vec3
    """slack of the allocation: asked minus achieved (object frame)"""
    theta_hat: Annotated[tuple[float, ...], Floats(4)]
    psi_hat: Annotated[tuple[float, ...], Floats(6)]
    """[mu m g, b_v, tau_c, b_w, mu g m r_x, mu g m r_y]"""
    robots: Annotated[tuple[str, ...], Strs(ROBOT_ID, max_n=64)]
    faces: Annotated[tuple[str, ...], Strs(Str(max_len=2, choices=FACES), max_n=64)]
    """the face each robot is assigned this tick, by its agent or the coordinator (same order as robots)"""
    in_contact: Annotated[tuple[float, ...], Floats(min_n=0, max_n=64)]
    """1.0 for robots in contact, 0.0 otherwise (same order as robots)"""
    force_n: Annotated[tuple[float, ...], Floats(min_n=0, max_n=64)]
    force_limit_n: Annotated[tuple[float, ...], Floats(min_n=0, max_n=64)]
    """each robot's force limit this tick (what it reported, capped by the coordinator's ceiling)"""
    offset_m: Annotated[tuple[float, ...], Floats(min_n=0, max_n=64)]
    solve_time_s: Annotated[float, Float(0.0)]
    status: Annotated[str, Str(max_len=64)]

    def _check(self, path: str) -> None:
        for name in ("faces", "in_contact", "force_n", "force_limit_n", "offset_m"):
            if len(getattr(self, name)) != len(self.robots):
                raise FieldError(f"{path}.{name}", f"expected {len(self.robots)} numbers like robots")


class PlanReason(StrEnum):
    """Why the coordinator planned the object's way to its goal (again)."""

    START = "start"
    STRAYED = "strayed"
    """the object came further off the plan than the replanning bound"""
    TEAM_CHANGED = "team_changed"
    """a robot joined or left, and with it what the team can push"""


MAX_PLAN_POINTS = 2000


@dataclass(frozen=True, slots=True)
class PathPlan(Message):
    """The object's way to its goal as the coordinator planned it (``coordinator.course``): the waypoints of
    p (x, y, yaw; m, rad) at ``times_s``, the desired trajectory from ``sim_time_s`` until the next plan."""

    KIND = "path_plan"
    MAX_BYTES = 128 * 1024
    step: Step
    sim_time_s: TimeS
    index: Annotated[int, Int(0)]
    """0 for the first plan, one more for each replan"""
    reason: Annotated[PlanReason, Choice(PlanReason)]
    times_s: Annotated[tuple[float, ...], Floats(min_n=2, max_n=MAX_PLAN_POINTS)]
    points: Annotated[tuple[float, ...], Floats(min_n=6, max_n=3 * MAX_PLAN_POINTS)]
    """three numbers per waypoint: x, y, yaw"""
    length_m: Annotated[float, Float(0.0)]
    """of the path of p"""

    def _check(self, path: str) -> None:
        if len(self.points) != 3 * len(self.times_s):
            raise FieldError(f"{path}.points", f"expected 3 numbers per time ({3 * len(self.times_s)}), "
                             f"got {len(self.points)}")  # fmt: skip
        if any(b <= a for a, b in pairwise(self.times_s)):
            raise FieldError(f"{path}.times_s", "must be strictly increasing")

    def trajectory(self) -> TrajectorySpec:
        """The desired trajectory the plan gives: through its waypoints at its times."""
        p = self.points
        waypoints = tuple((p[i], p[i + 1], p[i + 2]) for i in range(0, len(p), 3))
        return TrajectorySpec(kind="waypoints", times_s=self.times_s, yaw="given", points=waypoints)


MESSAGE_TYPES: tuple[type[Message], ...] = (
    WorldTick,
    PlanTick,
    ObjectState,
    RobotState,
    RobotCommand,
    StepDone,
    Working,
    Allocation,
    AgentStatus,
    SpawnRequest,
    SpawnReply,
    WorldInfo,
    WorldEvent,
    ProcessStats,
    CoordinatorLog,
    PathPlan,
)
