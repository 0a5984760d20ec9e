"""The lockstep benchmark of ``quadteam bench``: whole runs of a team, measured by the simulator.

Each case is a real team of OS processes over Zenoh (simulator, coordinator, agents, recorder); the figures
are the simulator's control ticks per wall-clock second over the run (500 ticks = 1 s of simulated time)
and the real-time factor. The team stands side by side on the -x face of a box made long enough for it.
"""

from __future__ import annotations

import tempfile
import tomllib
from dataclasses import dataclass
from pathlib import Path

from protocol.scenario import Scenario, load_scenario, parse_scenario
from quadteam.kinds import kind_spec
from quadteam.run import RunOptions, run_scenario

_TEMPLATE = """
name = "bench_{n}"
duration = {duration}
seed = 0
[object]
shape = "box"
size = [1.0, {face_m}, 0.4]
mass = 6.0
com_offset = [0.0, 0.0]
reference_point = [0.0, 0.0]
initial_pose = [0.0, 0.0, 0.0]
[[terrain]]
friction = 0.4
region = [-20.0, 20.0, -20.0, 20.0]
[trajectory]
kind = "line"
points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
times = [0.0, {duration}]
"""

_ROBOT = """
[[robot]]
id = "r{i}"
face = "-x"
offset = {offset}
start = [-1.5, {offset}, 0.0]
join_at = 0.0
"""


@dataclass(frozen=True, slots=True)
class BenchResult:
    kind: str
    robots: int
    sim_time_s: float
    wall_time_s: float
    ticks_per_s: float
    real_time_factor: float
    missed_deadlines: int


def bench_scenario_text(robots: int, duration_s: float, width_m: float) -> str:
    """The bench world for ``robots`` robots ``width_m`` wide: side by side on the -x face, 5 cm apart."""
    pitch = width_m + 0.05
    face_m = max(0.8, robots * pitch + 0.1)
    offsets = [pitch * (i - (robots - 1) / 2) for i in range(robots)]
    text = _TEMPLATE.format(n=robots, duration=duration_s, face_m=round(face_m, 3))
    return text + "".join(_ROBOT.format(i=i + 1, offset=round(o, 3)) for i, o in enumerate(offsets))


def bench_scenario(kind: str, robots: int, duration_s: float) -> Scenario:
    """The bench world for a team of ``robots`` of ``kind``."""
    text = bench_scenario_text(robots, duration_s, kind_spec(kind).width_m)
    return parse_scenario(tomllib.loads(text), f"bench_{kind}_{robots}")


def run_lockstep(kind: str, robots: int, duration_s: float, out: Path) -> BenchResult:
    """One lockstep run of the bench world with its team; its log and report go to ``out``."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"bench_{kind}_{robots}.toml"
        path.write_text(bench_scenario_text(robots, duration_s, kind_spec(kind).width_m))
        metrics, _ = run_scenario(
            load_scenario(path),
            str(path),
            RunOptions(robots=kind, out_dir=out, progress=False, log_level="warning", plots=False),
        )
    return BenchResult(kind, robots, metrics.sim_time_s, metrics.wall_time_s, metrics.ticks_per_s,
                       metrics.real_time_factor, metrics.missed_deadlines)  # fmt: skip


def format_results(results: list[BenchResult]) -> str:
    lines = [
        "| team | sim time (s) | wall time (s) | ticks/s | real-time factor | missed deadlines |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r.robots} {r.kind} | {r.sim_time_s:.1f} | {r.wall_time_s:.2f} | {r.ticks_per_s:.0f} | "
        f"{r.real_time_factor:.2f} | {r.missed_deadlines} |"
        for r in results
    ]
    return "\n".join(lines)
