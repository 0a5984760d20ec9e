"""``quadteam bench``: the lockstep loop's speed with 1 and 3 robots, measured on whole runs.

Each case is a real team of OS processes over Zenoh (simulator, coordinator, agents, recorder); the figure is
the simulator's control ticks per wall-clock second over the run (500 ticks = 1 s of simulated time).
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

from protocol.scenario import load_scenario
from quadteam.run import RunOptions, run_scenario

_TEMPLATE = """
name = "bench_{n}"
duration = {duration}
seed = 0
[object]
shape = "box"
size = [1.0, 0.8, 0.4]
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
    robots: int
    sim_time_s: float
    wall_time_s: float
    ticks_per_s: float
    real_time_factor: float
    missed_deadlines: int


def bench_scenario_text(robots: int, duration_s: float) -> str:
    offsets = [0.0] if robots == 1 else [-0.3 + 0.6 * i / (robots - 1) for i in range(robots)]
    text = _TEMPLATE.format(n=robots, duration=duration_s)
    return text + "".join(_ROBOT.format(i=i + 1, offset=round(o, 3)) for i, o in enumerate(offsets))


def run_bench(robot_counts: tuple[int, ...], duration_s: float, out: Path, kind: str) -> list[BenchResult]:
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in robot_counts:
            path = Path(tmp) / f"bench_{n}.toml"
            path.write_text(bench_scenario_text(n, duration_s))
            metrics, _ = run_scenario(
                load_scenario(path),
                str(path),
                RunOptions(robots=kind, out_dir=out / f"{kind}_{n}", progress=False, log_level="warning"),
            )
            results.append(
                BenchResult(
                    n,
                    metrics.sim_time_s,
                    metrics.wall_time_s,
                    metrics.ticks_per_s,
                    metrics.real_time_factor,
                    metrics.missed_deadlines,
                )
            )
    (out / "bench.json").write_text(json.dumps([asdict(r) for r in results], indent=2) + "\n")
    return results


def format_results(results: list[BenchResult]) -> str:
    lines = [
        "| robots | sim time (s) | wall time (s) | ticks/s | real-time factor | missed deadlines |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r.robots} | {r.sim_time_s:.1f} | {r.wall_time_s:.2f} | {r.ticks_per_s:.0f} | "
        f"{r.real_time_factor:.2f} | {r.missed_deadlines} |"
        for r in results
    ]
    return "\n".join(lines)
