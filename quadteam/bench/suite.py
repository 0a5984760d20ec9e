"""``quadteam bench [--quick] [--out DIR]``: every speed figure of the project, into bench.json and bench.md.

In order, each on the machine as it is (the load average is recorded before and after):
1. one A1's MPC update (condensing and QP) and whole agent tick, in-process, and the agent's own work per
   tick in CPU time (``mpc.py``);
2. the allocation QP for 2, 3, 6 and 12 robots and the coordinator's whole tick for 3 (``allocation.py``);
3. MuJoCo's physics step alone for 1, 3 and 6 A1s: the floor of the simulator (``floors.py``);
4. the lockstep round trip against a raw Zenoh ping-pong of the same bytes (``pingpong.py``), the CPU
   time each costs one side, and the round trip's own Python work (with the raw one, its floor);
5. whole lockstep runs (every process, over Zenoh) of 1, 3 and 6 A1s and 12 pushers in the default order,
   1 and 3 A1s again in the other order (``simulator.lockstep``), and the same teams' compute in one process
   without messaging (``lockstep.py``, ``floors.py``); that times the cores is the ceiling no distributed run
   can pass.

bench.md ends with the project's speed targets (``targets.py``), beside an earlier run's figures when
``--before OLD/bench.json`` is given.

Times are in ms, as ``{"p50": median, "p99": 99th percentile}``. ``--quick`` shortens every case (to check
that the benchmark works, as CI does: its figures are not worth quoting).
"""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadteam.bench.allocation import time_allocation
from quadteam.bench.floors import inprocess_team, physics_step
from quadteam.bench.lockstep import BenchResult, bench_scenario, format_results, run_lockstep
from quadteam.bench.pingpong import lockstep_work, measure
from quadteam.bench.targets import format_targets
from quadteam.bench.tick_trace import TickPhases, format_tick_phases, traced_run
from robot_agent.a1.behaviour import A1
from simulator.lockstep import DEFAULT_LOCKSTEP, Lockstep
from simulator.simulation import DEFAULT_CONTROL_PERIOD_S

if TYPE_CHECKING:
    from quadteam.bench.mpc import MpcBench  # MuJoCo and the A1: imported by run_suite when it runs

TEAMS = (("a1", 1), ("a1", 3), ("a1", 6), ("pusher", 12))
"""the lockstep runs: (kind, robots)"""
OTHER_ORDER_TEAMS = (("a1", 1), ("a1", 3))
"""the teams run again in the other lockstep order than the default (``OTHER_ORDER``), to compare the two"""
OTHER_ORDER = next(order for order in Lockstep if order is not DEFAULT_LOCKSTEP)
TRACED = ("a1", 1)
"""the lockstep run that is also traced (``tick_trace.py``)"""
IN_PROCESS = TEAMS
"""the teams also run in one process, for ``distributed_over_inprocess`` and the ceiling"""


@dataclass(frozen=True, slots=True)
class Lengths:
    """How long each case runs."""

    mpc_s: float
    allocation_ticks: int
    physics_steps: int
    round_trips: int
    team_s: float
    """simulated seconds of each lockstep run and of its in-process twin"""


FULL = Lengths(mpc_s=10.0, allocation_ticks=2000, physics_steps=2000, round_trips=2000, team_s=10.0)
QUICK = Lengths(mpc_s=0.3, allocation_ticks=200, physics_steps=200, round_trips=200, team_s=0.5)


def machine() -> dict[str, Any]:
    """What the figures were measured on."""
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": model or platform.processor(), "cores": os.cpu_count(), "system": platform.platform(),
            "python": platform.python_version()}  # fmt: skip


@dataclass(frozen=True, slots=True)
class SuiteResult:
    """What ``run_suite`` measured: bench.json's content, and what bench.md shows beside it."""

    figures: dict[str, Any]
    """bench.json: times in ms as {p50, p99}, ratios, real-time factors, the machine"""
    lockstep_runs: tuple[BenchResult, ...]
    mpc: MpcBench
    tick_phases: dict[str, TickPhases]
    """one A1's traced lockstep run: each phase's moment in a tick"""


def run_suite(quick: bool, out: Path, progress: Callable[[str], None] = lambda _: None) -> SuiteResult:
    """Run every case (the lockstep runs' folders go under ``out``)."""
    from quadteam.bench.mpc import run_mpc_bench  # MuJoCo and the A1: slow to import

    lengths = QUICK if quick else FULL
    load_before = os.getloadavg()
    started = time.monotonic()
    progress("MPC and agent tick (one A1, in-process)")
    mpc = run_mpc_bench(lengths.mpc_s)
    progress("allocation QP and coordinator tick")
    allocation = {n: time_allocation(n, lengths.allocation_ticks) for n in (2, 3, 6, 12)}
    progress("physics step")
    physics = {n: physics_step(bench_scenario("a1", n, 1.0), "a1", lengths.physics_steps) for n in (1, 3, 6)}
    progress("lockstep round trip against a raw Zenoh ping-pong")
    trips = measure(lengths.round_trips)
    trip_work = lockstep_work(lengths.round_trips)
    runs: dict[str, BenchResult] = {}
    phases: dict[str, TickPhases] = {}
    for kind, n in TEAMS:
        progress(f"lockstep run: {n} {kind}")
        if (kind, n) == TRACED:  # the same run, noting where its ticks' time goes (microseconds per tick)
            runs[f"{kind}_{n}"], phases = traced_run(kind, n, lengths.team_s, out / f"{kind}_{n}")
        else:
            runs[f"{kind}_{n}"] = run_lockstep(kind, n, lengths.team_s, out / f"{kind}_{n}")
    for kind, n in OTHER_ORDER_TEAMS:
        progress(f"lockstep run, {OTHER_ORDER} order: {n} {kind}")
        name = f"{kind}_{n}_{OTHER_ORDER}"
        runs[name] = run_lockstep(kind, n, lengths.team_s, out / name, OTHER_ORDER)
    floors = {}
    for kind, n in IN_PROCESS:
        progress(f"in-process run: {n} {kind}")
        floors[f"{kind}_{n}"] = inprocess_team(bench_scenario(kind, n, lengths.team_s), kind, lengths.team_s)
    a1_every = A1.control_every(DEFAULT_CONTROL_PERIOD_S)  # the A1 decides every other tick
    figures = {
        "quick": quick,
        "mpc_update_ms": mpc.mpc_trot.total.to_json(),
        "mpc_solve_ms": mpc.mpc_trot.qp.to_json(),
        "agent_tick_ms": mpc.tick.to_json(),
        "agent_work_ms": mpc.agent_cpu.to_json(),
        "agent_work_per_tick_ms": round(mpc.agent_cpu.mean_ms / a1_every, 4),
        "coordinator_tick_ms": allocation[3].tick.to_json(),
        "allocation_ms": {f"n{n}": t.allocation.to_json() for n, t in allocation.items()},
        "physics_step_ms": {f"r{n}": p.to_json() for n, p in physics.items()},
        "lockstep_rtt_ms": trips.lockstep.to_json(),
        "raw_zenoh_rtt_ms": trips.raw.to_json(),
        "lockstep_rtt_ratio": round(trips.ratio, 3),
        "lockstep_work_ms": trip_work.to_json(),
        "lockstep_rtt_ratio_floor": round(
            (trips.raw.median_ms + trip_work.median_ms) / trips.raw.median_ms, 3
        ),
        "lockstep_rtt_cpu_ms": trips.lockstep_cpu.to_json(),
        "raw_zenoh_rtt_cpu_ms": trips.raw_cpu.to_json(),
        "real_time_factor": {name: round(r.real_time_factor, 3) for name, r in runs.items()},
        "missed_deadlines": {name: r.missed_deadlines for name, r in runs.items()},
        "cpu_ms_per_tick": {name: r.cpu.to_json() for name, r in runs.items()},
        "inprocess_real_time_factor": {name: round(f.real_time_factor, 3) for name, f in floors.items()},
        "distributed_over_inprocess": {
            name: round(f.real_time_factor / max(runs[name].real_time_factor, 1e-9), 3)
            for name, f in floors.items()
        },
        # messaging for free and every core busy all the time: no distributed run can do better
        "ceiling_real_time_factor": {
            name: round(f.real_time_factor * (os.cpu_count() or 1), 3) for name, f in floors.items()
        },
        "tick_phases_a1_1": {name: p.to_json() for name, p in phases.items()},
        "machine": {
            **machine(),
            "load_before": [round(x, 2) for x in load_before],
            "load_after": [round(x, 2) for x in os.getloadavg()],
            "wall_time_s": round(time.monotonic() - started, 1),
        },
    }
    return SuiteResult(figures, tuple(runs.values()), mpc, phases)


def write_outputs(
    result: SuiteResult, out: Path, before: dict[str, Any] | None = None
) -> tuple[Path, Path]:
    """bench.json (the figures) and bench.md (the same as tables, with the machine, and the targets beside
    ``before``'s figures when given) in ``out``."""
    from quadteam.bench.mpc import format_mpc_bench

    out.mkdir(parents=True, exist_ok=True)
    json_path, md_path = out / "bench.json", out / "bench.md"
    json_path.write_text(json.dumps(result.figures, indent=2) + "\n")
    mpc = "## One A1 in-process (`mpc.py`)\n\n" + format_mpc_bench(result.mpc)
    phases = (
        "## Where a lockstep tick's time goes (one A1, traced: `quadteam/bench/tick_trace.py`)\n\n"
        "Each phase's median moment, ms after the simulator starts building the tick's states.\n\n"
        + format_tick_phases(result.tick_phases)
    )
    targets = "## Targets\n\n" + format_targets(result.figures, before)
    md_path.write_text(
        format_markdown(result.figures, result.lockstep_runs)
        + "\n\n"
        + "\n\n".join((phases, mpc, targets))
        + "\n"
    )
    return json_path, md_path


def _cell(p: dict[str, float]) -> str:
    return f"{p['p50']:.3f} / {p['p99']:.3f}"


def format_markdown(f: dict[str, Any], runs: Sequence[BenchResult]) -> str:
    m = f["machine"]
    title = "# quadteam bench" + (" (--quick: short cases, figures not worth quoting)" if f["quick"] else "")
    rows = [
        ("MPC update (model, condensing, QP), trotting", _cell(f["mpc_update_ms"])),
        ("MPC QP solve alone, trotting", _cell(f["mpc_solve_ms"])),
        ("whole A1 agent decision (250 Hz: every other tick)", _cell(f["agent_tick_ms"])),
        ("A1 agent's own work per decision (behaviour, signing, encoding), CPU; mean",
         f"{_cell(f['agent_work_ms'])}; {f['agent_work_ms']['mean']:.3f}"),
        ("A1 agent's own work per 2 ms tick, mean", f"{f['agent_work_per_tick_ms']:.3f}"),
        ("whole coordinator tick, 3 robots", _cell(f["coordinator_tick_ms"])),
        *((f"allocation QP, {k[1:]} robots", _cell(v)) for k, v in f["allocation_ms"].items()),
        *((f"physics step, {k[1:]} A1s", _cell(v)) for k, v in f["physics_step_ms"].items()),
        ("lockstep round trip (simulator, agent, simulator: messaging only)", _cell(f["lockstep_rtt_ms"])),
        ("raw Zenoh ping-pong, same bytes", _cell(f["raw_zenoh_rtt_ms"])),
        ("lockstep round trip over raw (medians)", f"{f['lockstep_rtt_ratio']:.2f}"),
        ("its own Python work (encode, decode, sign, verify), in one process", _cell(f["lockstep_work_ms"])),
        ("lockstep over raw at best: (raw + that work) / raw", f"{f['lockstep_rtt_ratio_floor']:.2f}"),
        ("CPU per lockstep round trip, the simulator's side", _cell(f["lockstep_rtt_cpu_ms"])),
        ("CPU per raw round trip, one side: a message sent, one received", _cell(f["raw_zenoh_rtt_cpu_ms"])),
        *(
            (f"in-process real-time factor, {k}", f"{v:.2f}")
            for k, v in f["inprocess_real_time_factor"].items()
        ),
        *(
            (f"distributed over in-process, {k} (ratio of real-time factors)", f"{v:.2f}")
            for k, v in f["distributed_over_inprocess"].items()
        ),
        *(
            (f"ceiling, {k}: in-process x {m['cores']} cores (free messaging, every core busy)", f"{v:.2f}")
            for k, v in f["ceiling_real_time_factor"].items()
        ),
    ]
    lines = [
        title,
        "",
        f"Machine: {m['cpu']}, {m['cores']} cores, {m['system']}, Python {m['python']}; load average "
        f"{' '.join(map(str, m['load_before']))} before, {' '.join(map(str, m['load_after']))} after; "
        f"{m['wall_time_s']:.0f} s in all. Times in ms, median / p99.",
        "",
        "| figure | value |",
        "|---|---|",
        *(f"| {name} | {value} |" for name, value in rows),
        "",
        "## Lockstep runs (every process over Zenoh, with the coordinator and the recorder)",
        "",
        format_results(runs),
    ]
    return "\n".join(lines)
