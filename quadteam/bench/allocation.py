"""The allocation case of ``quadteam bench``: level 2 (the QP) and a whole coordinator tick, per team size.

In-process and warm-started as in a run: a smoothly changing wrench over ``ticks`` ticks, every robot in
contact, robots spread over the four faces of a 1.2 m x 0.8 m footprint.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from coordinator.allocation import Allocator, ContactSite
from coordinator.planner import Planner, PlannerConfig, RobotReport
from protocol.geometry import face
from protocol.scenario import TrajectorySpec
from protocol.trajectory import Trajectory
from quadteam.bench.stats import Percentiles

FOOTPRINT = (0.0, 1.2, -0.4, 0.4)
FILL_ORDER = ("-x", "-y", "+y", "+x")
"""the faces robots are put on, round and round: behind first, then the sides, then the front"""


@dataclass(frozen=True, slots=True)
class AllocationTiming:
    robots: int
    allocation: Percentiles
    """the allocation QP alone"""
    tick: Percentiles
    """the whole coordinator tick (Planner.plan)"""


def _team(n: int) -> list[tuple[str, float]]:
    """(face, nominal offset) of n robots, spread round the faces and along each face."""
    per_face = [sum(1 for i in range(n) if i % 4 == k) for k in range(4)]
    team = []
    for k, count in enumerate(per_face):
        half = face(FOOTPRINT, FILL_ORDER[k]).half_length_m - 0.1
        team += [(FILL_ORDER[k], -half + 2 * half * (j + 0.5) / count) for j in range(count)]
    return team


def time_allocation(n: int, ticks: int = 2000) -> AllocationTiming:
    team = _team(n)
    sites = []
    for i, (name, offset) in enumerate(team):
        f = face(FOOTPRINT, name)
        sites.append(
            ContactSite(f"r{i}", name, f.point(offset), f.normal, f.tangent, -0.05, 0.05, 40.0, True)
        )
    allocator, force, offset = Allocator(), np.zeros(n), np.zeros(n)
    solve = []
    for k in range(ticks):
        wrench = np.array([30 + 10 * np.sin(k / 50), 10 * np.cos(k / 70), 2 * np.sin(k / 30)])
        start = time.perf_counter()
        result = allocator.allocate(sites, wrench, force, offset)
        solve.append(time.perf_counter() - start)
        force, offset = result.force_n, result.offset_m
    line = TrajectorySpec(kind="line", times_s=(0.0, 20.0), points=((0.0, 0.0, 0.0), (2.0, 0.0, 0.3)))
    planner = Planner(PlannerConfig(), FOOTPRINT, Trajectory.from_spec(line))
    reports = []
    for i, (name, off) in enumerate(team):
        x, y = face(FOOTPRINT, name).point(off)  # at rest with p at the origin: object frame = world
        reports.append(RobotReport(f"r{i}", name, off, True, (float(x), float(y)), 40.0))
    tick = []
    for k in range(ticks):
        q = np.array([0.001 * k, 0.0, 0.0])
        start = time.perf_counter()
        planner.plan(k, 0.01 * k, q, np.array([0.1, 0.0, 0.0]), reports, 0.01)
        tick.append(time.perf_counter() - start)
    return AllocationTiming(n, Percentiles.of(solve), Percentiles.of(tick))
