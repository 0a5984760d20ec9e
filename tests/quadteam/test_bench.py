"""``quadteam bench``'s machinery (CI runs the whole ``--quick`` suite; no test asserts a timing)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from protocol.tick_trace import Phase
from quadteam.bench.floors import inprocess_team, physics_step
from quadteam.bench.lockstep import BenchResult, CpuPerTick, bench_scenario
from quadteam.bench.pingpong import WARM_UP, lockstep_work, measure
from quadteam.bench.stats import Percentiles
from quadteam.bench.suite import FULL, QUICK, SuiteResult, format_markdown, write_outputs
from quadteam.bench.targets import format_targets
from quadteam.bench.tick_trace import TickPhases
from quadteam.team.feasibility import check_team_fits, push_direction_warnings
from robot_agent.kinds import kind_figures
from simulator.lockstep import Lockstep


@pytest.mark.parametrize(("kind", "robots"), [("a1", 1), ("a1", 6), ("pusher", 12)])
def test_the_bench_world_has_room_for_its_team(kind: str, robots: int) -> None:
    scenario = bench_scenario(kind, robots, 1.0)
    assert len(scenario.robots) == robots
    check_team_fits(scenario, kind_figures(kind).width_m, kind_figures(kind).length_m)  # raises if not


@pytest.mark.parametrize("duration_s", [QUICK.team_s, FULL.team_s])
def test_the_bench_worlds_path_needs_no_push_its_team_cannot_give_quick_or_full(duration_s: float) -> None:
    scenario = bench_scenario("a1", 3, duration_s)
    assert push_direction_warnings(scenario, kind_figures("a1").width_m) == []


def test_percentiles_need_samples_and_give_ms() -> None:
    assert Percentiles.of([0.001, 0.002, 0.003]).to_json()["p50"] == 2.0
    with pytest.raises(ValueError, match="no samples"):
        Percentiles.of([])


def test_the_floors_run_the_team_in_one_process() -> None:
    scenario = bench_scenario("a1", 1, 0.1)
    assert physics_step(scenario, "a1", 20).median_ms > 0
    run = inprocess_team(scenario, "a1", 0.1)
    assert run.ticks == 50 and run.sim_time_s == pytest.approx(0.1) and run.real_time_factor > 0


def _children() -> set[int]:
    return {
        int(pid)
        for task in Path("/proc/self/task").iterdir()
        for pid in (task / "children").read_text().split()
    }


@pytest.mark.system
def test_the_ping_pong_measures_both_round_trips_and_leaves_no_process() -> None:
    before = _children()
    trips = measure(20)
    assert trips.lockstep.median_ms > 0 and trips.raw.median_ms > 0 and trips.ratio > 0
    assert trips.raw_cpu.median_ms > 0 and trips.lockstep_cpu.median_ms > 0
    assert trips.bytes_out > 500 and trips.bytes_back > 500  # three states out, a command back
    assert _children() == before


@pytest.mark.system
def test_the_ping_pong_echo_is_a_process_that_stops_on_sigterm(tmp_path: Path) -> None:
    child = subprocess.Popen([sys.executable, "-m", "quadteam.bench.pingpong", "--listen", "tcp/127.0.0.1:0"])
    try:
        with pytest.raises(subprocess.TimeoutExpired):
            child.wait(timeout=2.0)  # it serves until told to stop
    finally:
        child.terminate()
    assert child.wait(timeout=10.0) == 0


def _figures() -> dict:
    p = {"p50": 0.2, "p99": 0.5, "mean": 0.25}
    return {
        "quick": True,
        "mpc_update_ms": p, "mpc_solve_ms": p, "agent_tick_ms": p, "agent_work_ms": p,
        "agent_work_per_tick_ms": 0.125,
        "coordinator_tick_ms": p,
        "allocation_ms": {"n2": p, "n3": p, "n6": p, "n12": p},
        "physics_step_ms": {"r1": p, "r3": p, "r6": p},
        "lockstep_rtt_ms": p, "raw_zenoh_rtt_ms": p, "lockstep_rtt_ratio": 1.0,
        "lockstep_work_ms": p, "lockstep_rtt_ratio_floor": 1.75,
        "lockstep_rtt_cpu_ms": p, "raw_zenoh_rtt_cpu_ms": {"p50": 0.15, "p99": 0.25},
        "real_time_factor": {"a1_1": 0.5, "a1_3": 0.2, "a1_6": 0.1, "pusher_12": 0.1},
        "missed_deadlines": {"a1_1": 0, "a1_3": 0, "a1_6": 0, "pusher_12": 0},
        "cpu_ms_per_tick": {"a1_1": {"simulator": 0.5, "coordinator": 0.25, "agents": 1.0}},
        "inprocess_real_time_factor": {"a1_1": 1.0, "a1_3": 0.4, "a1_6": 0.2, "pusher_12": 1.5},
        "distributed_over_inprocess": {"a1_1": 2.0, "a1_3": 2.0, "a1_6": 2.0, "pusher_12": 15.0},
        "ceiling_real_time_factor": {"a1_1": 2.0, "a1_3": 0.8, "a1_6": 0.4, "pusher_12": 3.0},
        "machine": {"cpu": "test", "cores": 2, "system": "Linux", "python": "3.11", "load_before": [1.0],
                    "load_after": [1.0], "wall_time_s": 1.0},
    }  # fmt: skip


def test_bench_json_holds_every_figure_and_bench_md_shows_them(tmp_path: Path) -> None:
    from quadteam.bench.mpc import run_mpc_bench

    runs = (BenchResult("a1", 1, 0.5, 1.0, 250.0, 0.5, 0, CpuPerTick(0.5, 0.25, 1.0), Lockstep.PIPELINED),)
    phases = {"plain": TickPhases(40, {Phase.PUBLISH: 0.0, Phase.AGENT_DECIDED: 1.25}, 2.5)}
    write_outputs(SuiteResult(_figures(), runs, run_mpc_bench(0.1), phases), tmp_path)
    figures = json.loads((tmp_path / "bench.json").read_text())
    assert set(figures) == set(_figures())
    md = (tmp_path / "bench.md").read_text()
    assert "| allocation QP, 12 robots | 0.200 / 0.500 |" in md
    assert "| 1 a1 | pipelined | 0.5 | 1.00 | 250 | 0.50 | 0 | 0.50 / 0.25 / 1.00 / 1.75 |" in md
    assert "MPC update, trot" in md
    assert "| agent_decided | 1.250 |" in md and "| next tick's sim_publish (the period) | 2.500 |" in md
    assert "| CPU per raw round trip, one side: a message sent, one received | 0.150 / 0.250 |" in md
    assert "| ceiling, a1_3: in-process x 2 cores (free messaging, every core busy) | 0.80 |" in md
    assert "| lockstep over raw at best: (raw + that work) / raw | 1.75 |" in md
    assert "| real-time factor, 3 A1s | >= 1 | 0.2 | no |" in md
    assert "| A1 agent's own work per 2 ms tick, mean ms | <= 0.35 | 0.125 | yes |" in md


def test_the_targets_show_an_earlier_runs_figures_beside_and_a_figure_it_lacks_as_unmet() -> None:
    now = {**_figures(), "real_time_factor": {"a1_3": 1.2}}
    before = {"real_time_factor": {"a1_3": 0.45}}  # an older bench.json: no agent_work_per_tick_ms
    table = format_targets(now, before)
    assert "| real-time factor, 3 A1s | >= 1 | 0.45 | 1.2 | yes |" in table
    assert "| A1 agent's own work per 2 ms tick, mean ms | <= 0.35 | n/a | 0.125 | yes |" in table
    assert "| real-time factor, 1 A1 (lockstep, over Zenoh) | >= 2 | n/a | n/a | no |" in table
    # a team's agents' CPU is shown per robot
    assert "| A1 agent's whole CPU per tick in a team of 3, ms | <= 0.6 | n/a | n/a | no |" in table
    three = {"cpu_ms_per_tick": {"a1_3": {"agents": 1.5}}}
    assert "| <= 0.6 | 0.5 | yes |" in format_targets(three)


def test_the_lockstep_work_is_timed_on_a_command_that_passes_its_mac() -> None:
    assert lockstep_work(WARM_UP + 20).median_ms > 0


def test_bench_md_says_when_its_figures_come_from_the_quick_cases() -> None:
    assert "--quick" in format_markdown(_figures(), [])
    assert "--quick" not in format_markdown({**_figures(), "quick": False}, [])


def test_cpu_per_tick_is_read_by_role_from_the_processes_counters() -> None:
    counters = {"simulator": {"cpu_ms_per_tick": 1.5}, "coordinator": {"cpu_ms_per_tick": 0.5},
                "r1": {"cpu_ms_per_tick": 1.0}, "r2": {"cpu_ms_per_tick": 2.0},
                "r3": {"missing_states": 0.0}}  # fmt: skip
    cpu = CpuPerTick.of(counters)
    assert (cpu.simulator_ms, cpu.coordinator_ms, cpu.agents_ms, cpu.total_ms) == (1.5, 0.5, 3.0, 5.0)
    assert math.isnan(CpuPerTick.of({"simulator": {"cpu_ms_per_tick": 1.0}}).coordinator_ms)
