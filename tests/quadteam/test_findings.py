"""The findings' building blocks without a run: a phase's force-limited fraction, kind-specific scenarios."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import pytest

from protocol.messages import CoordinatorLog
from protocol.scenario import load_scenario
from quadteam.recording.runlog import RunLog
from quadteam.report.findings import EXPERIMENTS, check_terrain_transition
from quadteam.report.phases import Phase, force_limited_fraction
from scenarios import builtin_path

from helpers.messages_examples import EXAMPLES

BASE: CoordinatorLog = EXAMPLES["coordinator_log"]  # type: ignore[assignment]
LIMIT = 36.0


def _tick(
    t: float, forces: tuple[float, float], contact: tuple[float, float], residual_x: float
) -> CoordinatorLog:
    return dataclasses.replace(
        BASE, sim_time_s=t, wrench=(100.0, 0.0, 0.0), force_n=forces, force_limit_n=(LIMIT, LIMIT),
        in_contact=contact,
        residual=(residual_x, 0.0, 0.0),
    )  # fmt: skip


def test_a_tick_counts_as_force_limited_only_with_every_pusher_at_its_limit_and_the_wrench_out_of_reach() -> (
    None
):
    limit = LIMIT
    run = RunLog(coordinator=[
        _tick(0.0, (limit, limit), (1.0, 1.0), 20.0),  # both at the limit, 20 N short: limited
        _tick(0.1, (limit, 0.0), (1.0, 0.0), 20.0),  # the one robot in contact at its limit: limited
        _tick(0.2, (limit, 30.0), (1.0, 1.0), 20.0),  # one below its limit: not
        _tick(0.3, (limit, limit), (1.0, 1.0), 5.0),  # within the planner's tolerance (10 % + 1 N): not
        _tick(0.4, (0.0, 0.0), (0.0, 0.0), 100.0),  # nobody pushing: not
    ])  # fmt: skip
    assert force_limited_fraction(run, 0.0, 0.5) == pytest.approx(2 / 5)
    assert force_limited_fraction(run, 0.2, 0.5) == 0.0


def test_force_limited_fraction_of_a_phase_without_coordinator_ticks_is_nan() -> None:
    assert math.isnan(force_limited_fraction(RunLog(), 0.0, 1.0))


def test_heavy_join_runs_its_pusher_variant_with_pushers_and_itself_with_a1s() -> None:
    heavy = next(e for e in EXPERIMENTS if e.scenario == "heavy_join")
    assert (heavy.scenario_for("a1"), heavy.scenario_for("pusher")) == ("heavy_join", "heavy_join_pusher")
    a1, pusher = load_scenario(builtin_path("heavy_join")), load_scenario(builtin_path("heavy_join_pusher"))
    # the same box and team; only the ground (and so the force the box needs) differs
    assert pusher.object == a1.object
    assert [r.face for r in pusher.robots] == [r.face for r in a1.robots]
    assert a1.terrain[0].friction < pusher.terrain[0].friction


def _terrain(name: str, start_s: float, end_s: float, mean_m: float, max_m: float) -> Phase:
    return Phase(name, "terrain", start_s, end_s, 100, mean_m, mean_m, max_m, 0.0)


def test_terrain_transition_finds_hardwood_and_grass_whatever_friction_a_variant_drew() -> None:
    phases = (
        _terrain("object mu 0.341149", 0.0, 9.0, 0.05, 0.08),
        _terrain("object mu 0.782366, feet mu 0.341149", 9.0, 15.0, 0.40, 0.90),
        _terrain("object mu 0.782366", 15.0, 28.0, 0.20, 0.60),
    )
    report = SimpleNamespace(phases=phases, metrics=SimpleNamespace(final_position_error_m=0.1))
    grass, recovered = check_terrain_transition({"adaptive": report})  # type: ignore[dict-item]
    assert grass.holds and grass.measured == "0.400 m vs 0.050 m"
    assert recovered.holds and recovered.measured == "0.100 m vs peak 0.900 m"
    late = SimpleNamespace(phases=phases, metrics=SimpleNamespace(final_position_error_m=0.5))
    assert not check_terrain_transition({"adaptive": late})[1].holds  # type: ignore[dict-item]
