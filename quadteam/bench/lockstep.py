"""The lockstep benchmark of ``quadteam bench``: whole runs of a team, measured by the simulator.

Each case is a real team of OS processes over Zenoh (simulator, coordinator, agents, recorder); the figures
are the simulator's control ticks per wall-clock second over the run (500 ticks = 1 s of simulated time),
the real-time factor, and the CPU time each process spent per tick (what they report). The team stands
side by side on the -x face of a box made long enough for it.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

from protocol.keys import COORDINATOR_ID
from protocol.scenario import RobotSpec, Scenario, load_scenario
from protocol.tick_cpu import STAT_NAME
from quadteam.team.run import RunOptions, run_scenario
from robot_agent.kinds import kind_figures
from scenarios.box_world import box_world, write_world
from simulator.lockstep import DEFAULT_LOCKSTEP, Lockstep


@dataclass(frozen=True, slots=True)
class CpuPerTick:
    """The CPU time per tick of a run's processes, ms (``protocol.tick_cpu``; nan: not reported). The
    recorder, in the launcher's process, is not counted."""

    simulator_ms: float
    coordinator_ms: float
    agents_ms: float
    """all the robot agents together"""

    @staticmethod
    def of(process_counters: dict[str, dict[str, float]]) -> CpuPerTick:
        """From a run's ``process_counters`` (metrics.json): by participant id."""
        cpu = {pid: c[STAT_NAME] for pid, c in process_counters.items() if STAT_NAME in c}
        agents = [ms for pid, ms in cpu.items() if pid not in ("simulator", COORDINATOR_ID)]
        return CpuPerTick(cpu.get("simulator", math.nan), cpu.get(COORDINATOR_ID, math.nan),
                          sum(agents) if agents else math.nan)  # fmt: skip

    @property
    def total_ms(self) -> float:
        return self.simulator_ms + self.coordinator_ms + self.agents_ms

    def to_json(self) -> dict[str, float]:
        return {"simulator": round(self.simulator_ms, 3), "coordinator": round(self.coordinator_ms, 3),
                "agents": round(self.agents_ms, 3)}  # fmt: skip


@dataclass(frozen=True, slots=True)
class BenchResult:
    kind: str
    robots: int
    sim_time_s: float
    wall_time_s: float
    ticks_per_s: float
    real_time_factor: float
    missed_deadlines: int
    cpu: CpuPerTick
    lockstep: Lockstep = DEFAULT_LOCKSTEP


BENCH_SPEED_MPS = 0.1
"""the bench world's box is pushed along x this fast on average: 1 m over the full bench's 10 s run, and a
quick run's path no steeper (1 m in its 0.5 s would need a pull to stop)"""


def bench_scenario(kind: str, robots: int, duration_s: float) -> Scenario:
    """The bench world for a team of ``robots`` of ``kind``: side by side on the -x face, 5 cm apart, of a
    6 kg box on mu 0.4 made long enough for them, to be pushed along x at ``BENCH_SPEED_MPS`` over the
    run."""
    pitch = kind_figures(kind).width_m + 0.05
    face_m = max(0.8, robots * pitch + 0.1)
    offsets = [round(pitch * (i - (robots - 1) / 2), 3) for i in range(robots)]
    team = [RobotSpec(id=f"r{i + 1}", face="-x", offset_m=o, start=(-1.5, o, 0.0), join_at_s=0.0)
            for i, o in enumerate(offsets)]  # fmt: skip
    return box_world(f"bench_{robots}", duration_s, team, path_x_m=BENCH_SPEED_MPS * duration_s, mass_kg=6.0,
                     size_m=(1.0, round(face_m, 3), 0.4), friction=0.4)  # fmt: skip


def run_lockstep(
    kind: str, robots: int, duration_s: float, out: Path, lockstep: Lockstep = DEFAULT_LOCKSTEP
) -> BenchResult:
    """One lockstep run of the bench world with its team, in ``lockstep`` order; its log and report go to
    ``out``."""
    with tempfile.TemporaryDirectory() as tmp:
        path = write_world(
            bench_scenario(kind, robots, duration_s), Path(tmp) / f"bench_{kind}_{robots}.toml"
        )
        metrics, _ = run_scenario(
            load_scenario(path),
            str(path),
            RunOptions(robots=kind, out_dir=out, progress=False, log_level="warning", plots=False,
                       lockstep=lockstep),
        )
    return BenchResult(kind, robots, metrics.sim_time_s, metrics.wall_time_s, metrics.ticks_per_s,
                       metrics.real_time_factor, metrics.missed_deadlines,
                       CpuPerTick.of(metrics.process_counters), lockstep)  # fmt: skip


def format_results(results: list[BenchResult]) -> str:
    """The runs as a markdown table, with their CPU per tick (ms: simulator, coordinator, the agents)."""
    lines = [
        "| team | order | sim time (s) | wall time (s) | ticks/s | real-time factor | missed deadlines "
        "| CPU per tick, ms: simulator / coordinator / agents / all three |",
        "|---|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r.robots} {r.kind} | {r.lockstep} | {r.sim_time_s:.1f} | {r.wall_time_s:.2f} | "
        f"{r.ticks_per_s:.0f} | {r.real_time_factor:.2f} | {r.missed_deadlines} | {r.cpu.simulator_ms:.2f} / "
        f"{r.cpu.coordinator_ms:.2f} / {r.cpu.agents_ms:.2f} / {r.cpu.total_ms:.2f} |"
        for r in results
    ]
    return "\n".join(lines)
