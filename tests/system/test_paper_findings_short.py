"""The paper's findings (section IV) on short versions of three experiments, run for real with pushers.

Each test runs the team's processes (simulator, coordinator, agents, recorder) on a scenario of
``scenarios/ci/`` (a shorter version of the built-in experiment) and asserts every claim that
:mod:`quadteam.report.findings` states for it, no robot falling included. ``scripts/reproduce.py`` runs the
full experiments.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import scenarios
from protocol.scenario import load_scenario
from quadteam.report.compare import Variation, run_comparison
from quadteam.report.findings import EXPERIMENTS, Finding
from quadteam.team.run import RunOptions

pytestmark = pytest.mark.system

CI_SCENARIOS = Path(scenarios.__file__).parent / "ci"


def _findings(experiment_name: str, out_dir: Path) -> tuple[list[Finding], list[str]]:
    """Run the short version of an experiment's variants with pushers and check its findings; also how
    each variant's lockstep went (a missed deadline or a late command makes a run depend on the load)."""
    experiment = next(e for e in EXPERIMENTS if e.scenario == experiment_name)
    source = CI_SCENARIOS / f"{experiment_name}.toml"
    options = RunOptions(robots="pusher", progress=False)
    variation = Variation(experiment.option, experiment.values)
    # both variants at once: lockstep runs do not depend on what runs beside them
    results = run_comparison(load_scenario(source), str(source), options, [variation], out_dir, jobs=2)
    lockstep = [
        f"{v.name}: {r.metrics.missed_deadlines} missed deadlines, {r.metrics.late_commands} late commands"
        for v, r in results
    ]
    return experiment.findings({variant.settings[0][1]: report for variant, report in results}), lockstep


def _failed(findings: list[Finding], lockstep: list[str]) -> list[str]:
    failed = [f"{f.claim}: {f.measured}" for f in findings if not f.holds]
    return [*failed, *lockstep] if failed else []


def test_adaptive_law_reaches_the_target_while_pd_falls_short_with_loads_dropped(tmp_path: Path) -> None:
    findings, lockstep = _findings("adaptive_drop", tmp_path)
    assert len(findings) == 3 and not _failed(findings, lockstep), _failed(findings, lockstep)


def test_error_grows_when_the_object_reaches_grass_and_recovers_by_the_end(tmp_path: Path) -> None:
    findings, lockstep = _findings("terrain_transition", tmp_path)
    assert len(findings) == 3 and not _failed(findings, lockstep), _failed(findings, lockstep)


def test_error_falls_after_a_third_robot_joins_two_at_their_force_limit(tmp_path: Path) -> None:
    findings, lockstep = _findings("heavy_join", tmp_path)
    assert len(findings) == 3 and not _failed(findings, lockstep), _failed(findings, lockstep)
