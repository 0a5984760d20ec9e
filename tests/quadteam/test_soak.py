"""The soak benchmark (quadteam/bench/soak.py): its pure parts, and a short soak of real processes.

The short soak is 40 s of simulated time with a robot joining and one leaving every 8 s (by SIGTERM, SIGKILL
and its own scheduled leave), pushers; it asserts what the 10-minute one does, with generous memory bounds
and no timing.
"""

from __future__ import annotations

import itertools
import math
import os
from pathlib import Path

import pytest

from protocol.scenario import load_scenario
from quadteam.bench.soak import (
    HARNESS,
    MemorySample,
    SoakOptions,
    losses,
    memory_figures,
    memory_problems,
    plan_visits,
    read_rss_mb,
    run_soak,
    soak_scenario,
)
from scenarios.box_world import write_world


def test_visits_join_and_leave_at_every_period_in_turn_by_stop_kill_and_scheduled_leave() -> None:
    visits = plan_visits(SoakOptions(out_dir=Path("unused"), duration_s=600.0, period_s=30.0))
    assert [v.join_at_s for v in visits] == [30.0 * k for k in range(1, 20)]
    assert all(v.leave_at_s == w.join_at_s for v, w in itertools.pairwise(visits))
    assert [v.leave_by for v in visits[:4]] == ["stop", "kill", "leave_at", "stop"]
    assert visits[-1].leave_by == "end" and visits[-1].leave_at_s is None
    assert len({v.robot_id for v in visits}) == len(visits)


def test_the_soak_scenario_loads_and_schedules_every_visit(tmp_path: Path) -> None:
    options = SoakOptions(out_dir=tmp_path, duration_s=600.0, period_s=30.0)
    visits = plan_visits(options)
    path = tmp_path / "soak.toml"
    write_world(soak_scenario(options, visits), path)
    scenario = load_scenario(str(path))
    robots = {r.id: r for r in scenario.robots}
    assert set(robots) == {"r1"} | {v.robot_id for v in visits}
    for visit in visits:  # only a scheduled leave is in the scenario: the others leave by a signal
        assert robots[visit.robot_id].join_at_s == visit.join_at_s
        scheduled = visit.leave_at_s if visit.leave_by == "leave_at" else None
        assert robots[visit.robot_id].leave_at_s == scheduled


def test_memory_figures_tell_a_leak_from_a_buffer_that_fills_then_stays() -> None:
    options = SoakOptions(out_dir=Path("unused"), warmup_s=15.0, max_growth_mb=16.0, max_slope_mb_per_min=0.5)
    filling = [MemorySample(t, 100.0 + min(t, 120.0) / 20.0) for t in range(0, 601, 5)]  # +6 MB, then flat
    leaking = [MemorySample(t, 100.0 + t / 60.0) for t in range(0, 601, 5)]  # 1 MB per minute, forever
    flat = memory_figures("sim", filling, options)
    assert flat.flat and flat.start_mb == 100.0 and flat.end_mb == 106.0 and flat.max_mb == 106.0
    assert math.isclose(flat.late_slope_mb_per_min, 0.0, abs_tol=1e-9)
    leak = memory_figures("agent", leaking, options)
    assert not leak.flat and math.isclose(leak.slope_mb_per_min, 1.0, rel_tol=1e-9)
    assert memory_figures("short", [MemorySample(1.0, 50.0)], options).flat  # one sample: nothing to judge


def test_a_leak_in_a_team_process_is_a_problem_and_the_soaks_own_growth_is_not() -> None:
    options = SoakOptions(out_dir=Path("unused"), warmup_s=15.0, max_growth_mb=16.0, max_slope_mb_per_min=0.5)
    leaking = [MemorySample(t, 100.0 + t / 60.0) for t in range(0, 601, 5)]
    flat = [MemorySample(t, 100.0) for t in range(0, 601, 5)]
    memory = [memory_figures(name, leaking, options) for name in ("simulator", HARNESS)]
    memory.append(memory_figures("coordinator", flat, options))
    problems = memory_problems(memory)
    assert len(problems) == 1 and problems[0].startswith("simulator: memory not flat")


def test_only_loss_counters_that_are_not_zero_are_losses() -> None:
    counters = {
        "simulator": {"missed_deadlines": 0.0, "ticks_per_s": 300.0, "commands_after_leave": 1.0},
        "r1": {"missing_allocations": 2.0, "safe_ticks": 40.0},
    }
    assert losses(counters) == {"r1": {"missing_allocations": 2.0}}


def test_rss_of_this_process_is_read_and_of_a_missing_one_is_none() -> None:
    rss = read_rss_mb(os.getpid())
    assert rss is not None and rss > 1.0
    assert read_rss_mb(2**22 + 12345) is None


@pytest.mark.system
def test_short_soak_memory_stays_flat_and_nothing_is_lost(tmp_path: Path) -> None:
    options = SoakOptions(
        out_dir=tmp_path,
        duration_s=20.0,
        period_s=4.0,
        lead_s=2.0,
        warmup_s=2.0,
        max_growth_mb=64.0,  # generous: a short run is mostly warm-up
        namespace="qt_soak_test",
    )
    report = run_soak(options)
    print(report.table())  # the figures, for the record (pytest -s)
    assert report.ok, report.table()
    assert (tmp_path / "soak.json").exists() and (tmp_path / "soak.txt").exists()
    names = {m.process for m in report.memory}
    assert {"simulator", "coordinator", "agent-r1", "soak"} | {f"agent-r{k}" for k in range(2, 6)} <= names
    assert all(m.flat for m in report.memory)
    assert report.losses == {} and report.loss_events == {}
    # every tick the simulator put was seen, with its object state (pushers every other tick: 6 in 10)
    assert report.wire.ticks == report.wire.expected_ticks == report.wire.object_states > 5000
    assert report.wire.tick_gaps == 0
    assert report.exit_codes["agent-r3"] == -9 and report.exit_codes["agent-r2"] == 0
    assert report.departed == [{"name": "agent-r3", "exit_code": -9}]
    assert {"simulator", "coordinator", "r1", "r2", "r4", "r5"} <= set(report.counters)  # r3 was killed
    assert all(code is not None for code in report.exit_codes.values())  # every process has ended
