"""One coordinator tick without any I/O: level 1 (object wrench) then level 2 (its distribution).

The planner keeps what persists between ticks: the controller's estimates and each robot's last force and
offset (for the QP's smoothness terms and warm start). It reads only what sensors and messages give: the
object's measured state at p, its outline, and the robots' reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from coordinator.adaptive import AdaptiveController, AdaptiveGains, ControlOutput, PDController
from coordinator.allocation import AllocationResult, AllocationWeights, Allocator, ContactSite
from protocol.errors import FieldError
from protocol.geometry import face, rotation
from protocol.messages import Allocation, CoordinatorLog, RobotAllocation
from protocol.trajectory import Trajectory

CONTROLLERS = ("adaptive", "pd")
ALLOCATORS = ("qp", "heuristic")
DELIVERED_TOLERANCE = 0.1
"""adaptation pauses while the team cannot produce the asked wrench to within 10 % (+1 N)"""


@dataclass(frozen=True, slots=True)
class RobotReport:
    """A robot as the coordinator knows it this tick (from its AgentStatus)."""

    robot_id: str
    face: str
    nominal_offset_m: float
    in_contact: bool
    contact_point: tuple[float, float]
    """world frame, m"""
    force_limit_n: float
    """the largest push force the robot says it can give now, N"""


@dataclass(frozen=True, slots=True)
class PlannerConfig:
    """Which level-1 and level-2 laws run, and their limits."""

    controller: str = "adaptive"
    allocator: str = "qp"
    force_limit_n: float = 200.0
    """per robot, a ceiling on what it is asked whatever it reports (each robot reports its own limit)"""
    edge_margin_m: float = 0.1
    """contact points stay this far from the ends of a face"""
    robot_spacing_m: float = 0.2
    """contact points of two robots on one face stay this far apart (a robot's width, plus room)"""
    offset_rate_mps: float = 0.25
    """how fast a robot can slide its contact point along the face: bounds d's change per tick"""
    heuristic_gain_m_per_rad: float = 2.0
    """k_p^d of the heuristic baseline, eq. 28; 2 tracked a slow turn best (pusher RMSE 0.066 m, vs 0.124 m
    at 1 and 0.070 m at 3)"""
    contact_tolerance_m: float = 0.15
    """a reported contact point farther than this from its face is not believed"""
    gains: AdaptiveGains = field(default_factory=AdaptiveGains)
    weights: AllocationWeights = field(default_factory=AllocationWeights)

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise FieldError("controller", f"must be one of {list(CONTROLLERS)}, got {self.controller!r}")
        if self.allocator not in ALLOCATORS:
            raise FieldError("allocator", f"must be one of {list(ALLOCATORS)}, got {self.allocator!r}")
        for name in (
            "force_limit_n",
            "edge_margin_m",
            "robot_spacing_m",
            "offset_rate_mps",
            "heuristic_gain_m_per_rad",
            "contact_tolerance_m",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise FieldError(name, f"must be a finite number >= 0, got {value}")


@dataclass(frozen=True, slots=True)
class Plan:
    allocation: Allocation
    log: CoordinatorLog
    warnings: tuple[str, ...]


class Planner:
    def __init__(
        self, config: PlannerConfig, footprint_about_p: tuple[float, ...], trajectory: Trajectory
    ) -> None:
        self.config = config
        self.footprint = footprint_about_p
        self.trajectory = trajectory
        self.controller = (
            AdaptiveController(config.gains)
            if config.controller == "adaptive"
            else PDController(config.gains)
        )
        self.allocator = Allocator(config.weights)
        self._force: dict[str, float] = {}
        self._offset: dict[str, float] = {}
        self._delivered = True

    def _slots(self, reports: list[RobotReport]) -> dict[str, tuple[float, float]]:
        """Each robot's interval of positions along its face (from the face centre, m).

        Robots sharing a face get disjoint intervals split halfway between their nominal points and
        ``robot_spacing_m`` apart, so the QP can never ask two robots to pass through each other.
        """
        slots: dict[str, tuple[float, float]] = {}
        for name in {r.face for r in reports}:
            room = face(self.footprint, name).half_length_m - self.config.edge_margin_m
            on_face = sorted(
                (r for r in reports if r.face == name), key=lambda r: (r.nominal_offset_m, r.robot_id)
            )
            for i, r in enumerate(on_face):
                lo, hi = -room, room
                if i > 0:
                    lo = max(
                        lo,
                        0.5 * (on_face[i - 1].nominal_offset_m + r.nominal_offset_m)
                        + 0.5 * self.config.robot_spacing_m,
                    )
                if i + 1 < len(on_face):
                    hi = min(
                        hi,
                        0.5 * (r.nominal_offset_m + on_face[i + 1].nominal_offset_m)
                        - 0.5 * self.config.robot_spacing_m,
                    )
                # the nominal point itself stays allowed, even when robots are closer than the spacing
                slots[r.robot_id] = (min(lo, r.nominal_offset_m), max(hi, r.nominal_offset_m))
        return slots

    def _site(
        self, report: RobotReport, slot: tuple[float, float], q: np.ndarray, dt_s: float, warnings: list[str]
    ) -> ContactSite:
        f = face(self.footprint, report.face)
        in_contact = report.in_contact
        # d stays in the robot's slot and moves at most offset_rate_mps * dt_s per tick
        lo, hi = slot[0] - report.nominal_offset_m, slot[1] - report.nominal_offset_m
        previous, rate = self._offset.get(report.robot_id, 0.0), self.config.offset_rate_mps * dt_s
        if in_contact:
            # where the robot says it touches, in the object frame about p
            local = rotation(q[2]).T @ (np.asarray(report.contact_point) - q[:2])
            rel = local - f.centre
            off_face = abs(float(rel @ f.normal))
            past_end = abs(float(rel @ f.tangent)) - f.half_length_m
            if off_face > self.config.contact_tolerance_m or past_end > self.config.contact_tolerance_m:
                warnings.append(
                    f"{report.robot_id} reports contact at {local.round(3).tolist()} (object frame), "
                    f"{max(off_face, past_end):.2f} m off face {report.face}: not believed"
                )
                in_contact = False
        return ContactSite(
            robot_id=report.robot_id,
            face=report.face,
            nominal_point=f.point(report.nominal_offset_m),
            normal=f.normal,
            tangent=f.tangent,
            offset_lo_m=max(lo, min(previous - rate, hi)),
            offset_hi_m=min(hi, max(previous + rate, lo)),
            force_limit_n=min(report.force_limit_n, self.config.force_limit_n),
            in_contact=in_contact,
        )

    def plan(
        self,
        step: int,
        sim_time_s: float,
        q: np.ndarray,
        qd: np.ndarray,
        reports: list[RobotReport],
        dt_s: float,
    ) -> Plan:
        """Level 1 then level 2 for the object at (q, qd) (3,) world frame, at p."""
        warnings: list[str] = []
        desired = self.trajectory.sample(sim_time_s)
        reports = sorted(reports, key=lambda r: r.robot_id)
        slots = self._slots(reports)
        sites = [self._site(r, slots[r.robot_id], q, dt_s, warnings) for r in reports]
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            warnings.append(
                f"object state is not finite (q={q.tolist()}, qd={qd.tolist()}): no force this tick"
            )
            control = ControlOutput(np.zeros(3), np.zeros(3), np.zeros(4), np.zeros(4))
            sites = [replace(s, in_contact=False) for s in sites]
        else:
            control = self.controller.step(q, qd, desired, dt_s, adapt=self._delivered)
        rot = rotation(q[2]) if np.isfinite(q[2]) else np.eye(2)
        wrench_body = np.array([*(rot.T @ control.wrench[:2]), control.wrench[2]])
        ids = [r.robot_id for r in reports]
        prev_f = np.array([self._force.get(i, 0.0) for i in ids])
        prev_d = np.array([self._offset.get(i, 0.0) for i in ids])
        fixed = None
        if self.config.allocator == "heuristic":
            yaw_error = math.remainder(float(desired.q[2] - q[2]), 2 * math.pi) if np.isfinite(q[2]) else 0.0
            # eq. 28, unbounded; the minus sign because a push at +d along t_i turns the object clockwise
            fixed = np.full(len(ids), -self.config.heuristic_gain_m_per_rad * yaw_error)
        result = self.allocator.allocate(sites, wrench_body, prev_f, prev_d, fixed)
        for i, rid in enumerate(ids):
            self._force[rid], self._offset[rid] = float(result.force_n[i]), float(result.offset_m[i])
        asked = float(np.linalg.norm(wrench_body))
        self._delivered = float(np.linalg.norm(result.residual)) <= DELIVERED_TOLERANCE * asked + 1.0
        return Plan(
            self._allocation(step, sim_time_s, sites, result),
            self._log(step, sim_time_s, desired.q, q, control, rot, sites, result),
            tuple(warnings),
        )

    def _allocation(
        self, step: int, t: float, sites: list[ContactSite], result: AllocationResult
    ) -> Allocation:
        robots = tuple(
            RobotAllocation(
                robot_id=s.robot_id,
                active=s.in_contact,
                face=s.face,
                force_n=float(result.force_n[i]) if s.in_contact else 0.0,
                direction_body=s.normal,
                contact_point_body=s.point(float(result.offset_m[i])),
                contact_offset_m=float(result.offset_m[i]),
            )
            for i, s in enumerate(sites)
        )
        return Allocation(step=step, sim_time_s=t, robots=robots)

    def _log(
        self,
        step: int,
        t: float,
        q_d: np.ndarray,
        q: np.ndarray,
        control: ControlOutput,
        rot: np.ndarray,
        sites: list[ContactSite],
        result: AllocationResult,
    ) -> CoordinatorLog:
        achieved = np.array([*(rot @ result.achieved_wrench[:2]), result.achieved_wrench[2]])
        return CoordinatorLog(
            step=step,
            sim_time_s=t,
            controller=self.config.controller,
            allocator=self.config.allocator,
            desired_pose=q_d,
            measured_pose=np.nan_to_num(q),
            composite_error=control.composite_error,
            wrench=control.wrench,
            wrench_achieved=achieved,
            residual=result.residual,
            theta_hat=control.theta_hat,
            psi_hat=control.psi_hat,
            robots=tuple(s.robot_id for s in sites),
            in_contact=tuple(float(s.in_contact) for s in sites),
            force_n=result.force_n,
            force_limit_n=tuple(s.force_limit_n for s in sites),
            offset_m=result.offset_m,
            solve_time_s=result.solve_time_s,
            status=result.status,
        )
