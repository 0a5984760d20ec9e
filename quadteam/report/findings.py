"""The paper's four findings (section IV) as checks on the metrics of runs, and the runs that test them.

Each :class:`Experiment` names a built-in scenario and the variants to run (``--vary`` values); its ``check``
reads the variants' reports and returns the :class:`Finding` lines, each with the measured numbers and whether
the paper's claim holds. ``scripts/reproduce.py`` runs them and asserts the findings.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from quadteam.report.phases import Phase, object_mu
from quadteam.report.summary import Report


@dataclass(frozen=True, slots=True)
class Finding:
    """One claim of the paper, the numbers measured, and whether they bear it out."""

    claim: str
    measured: str
    holds: bool


LIMITED_BEFORE_JOIN = 0.5
"""heavy_join: the two robots count as force-limited before the join when they were allocated their force
limit with the asked wrench still out of reach in at least this fraction of the coordinator's ticks of the 5 s
before it (see :func:`quadteam.report.phases.force_limited_fraction`)"""
RECOVERED_FRACTION = 0.5
"""terrain_transition: recovered means the final error is at most this fraction of the peak error on grass"""
MIN_PHASE_S = 0.5
"""terrain_transition: shorter phases (a moment at a patch's edge) do not count for the mean error on grass"""


def _find_phase(report: Report, name: str) -> Phase:
    match = next((p for p in report.phases if p.name == name), None)
    if match is None:
        raise KeyError(f"{report.out_dir}: no phase {name!r} (phases: {[p.name for p in report.phases]})")
    return match


def _phase(report: Report, name: str) -> float:
    return _find_phase(report, name).mean_position_error_m


def check_adaptive_drop(reports: Mapping[str, Report]) -> list[Finding]:
    adaptive, pd = reports["adaptive"].metrics, reports["pd"].metrics
    return [
        Finding("adaptive: final position error < 0.1 m", f"{adaptive.final_position_error_m:.3f} m",
                adaptive.final_position_error_m < 0.1),
        Finding("PD: final position error at least 2x adaptive's",
                f"{pd.final_position_error_m:.3f} m vs {adaptive.final_position_error_m:.3f} m",
                pd.final_position_error_m >= 2 * adaptive.final_position_error_m),
    ]  # fmt: skip


def check_qp_vs_heuristic(reports: Mapping[str, Report]) -> list[Finding]:
    qp, heuristic = reports["qp"].metrics, reports["heuristic"].metrics
    return [
        Finding("QP: no contact loss", f"{qp.contact_losses} losses", qp.contact_losses == 0),
        Finding("heuristic: at least one contact loss", f"{heuristic.contact_losses} losses",
                heuristic.contact_losses >= 1),
        Finding("heuristic tracks worse (position RMSE)",
                f"{heuristic.position_rmse_m:.3f} m vs {qp.position_rmse_m:.3f} m",
                heuristic.position_rmse_m > qp.position_rmse_m),
    ]  # fmt: skip


def check_terrain_transition(reports: Mapping[str, Report]) -> list[Finding]:
    """Hardwood is where the object starts (the first terrain phase), grass the ground of highest friction it
    reaches (by phase, whatever friction a scenario variant drew)."""
    report = reports["adaptive"]
    terrain = [p for p in report.phases if p.kind == "terrain" and not math.isnan(object_mu(p.name))]
    grass_mu = max((object_mu(p.name) for p in terrain), default=math.nan)
    if not terrain or not grass_mu > object_mu(terrain[0].name):
        return [Finding("the object reaches the grass", "no phase with the object on higher friction", False)]
    hardwood = terrain[0].mean_position_error_m
    on_grass = [p for p in terrain if object_mu(p.name) == grass_mu]
    grass = max(
        (p.mean_position_error_m for p in on_grass if p.end_s - p.start_s >= MIN_PHASE_S), default=math.nan
    )
    peak = max(p.max_position_error_m for p in on_grass)
    final = report.metrics.final_position_error_m
    return [
        Finding("error on grass larger than on hardwood (mean position error)",
                f"{grass:.3f} m vs {hardwood:.3f} m", grass > hardwood),
        Finding(f"recovered by the end: final error at most {RECOVERED_FRACTION:g} x the peak on grass",
                f"{final:.3f} m vs peak {peak:.3f} m", final <= RECOVERED_FRACTION * peak),
    ]  # fmt: skip


def check_heavy_join(reports: Mapping[str, Report]) -> list[Finding]:
    report = reports["adaptive"]
    joined = [r for r in report.metrics.robots if r.joined_at and r.joined_at > 0]
    if not joined:
        return [Finding("a robot joins at run time", "none joined", False)]
    rid = joined[0].id
    window = _find_phase(report, f"5 s before {rid} joins")
    before, after = window.mean_position_error_m, _phase(report, f"last 5 s ({rid} in)")
    return [
        Finding(f"before {rid} joins the robots push at their force limit (asked wrench out of reach) in "
                f"at least {LIMITED_BEFORE_JOIN:.0%} of the ticks of the 5 s before",
                f"{window.force_limited_fraction:.0%} of the ticks",
                window.force_limited_fraction >= LIMITED_BEFORE_JOIN),
        Finding(f"error in the last 5 s smaller than in the 5 s before {rid} joins",
                f"{after:.3f} m vs {before:.3f} m", after < before),
    ]  # fmt: skip


def check_no_falls(reports: Mapping[str, Report], method: str) -> Finding:
    falls = reports[method].metrics.falls
    return Finding(f"{method}: no robot falls", f"{falls} falls", falls == 0)


@dataclass(frozen=True, slots=True)
class Experiment:
    """A scenario, the option varied and its values; ``method`` is the paper's method among them.

    ``kind_scenarios``: (robot kind, scenario) pairs for kinds that run a variant of the scenario (one tuned
    to that kind's force limit); every other kind runs ``scenario``.
    """

    scenario: str
    option: str
    values: tuple[str, ...]
    method: str
    check: Callable[[Mapping[str, Report]], list[Finding]]
    kind_scenarios: tuple[tuple[str, str], ...] = ()

    def scenario_for(self, robots: str) -> str:
        """The scenario this experiment runs with robots of kind ``robots``."""
        return dict(self.kind_scenarios).get(robots, self.scenario)

    def findings(self, reports: Mapping[str, Report]) -> list[Finding]:
        return [*self.check(reports), check_no_falls(reports, self.method)]


EXPERIMENTS = (
    Experiment("adaptive_drop", "controller", ("adaptive", "pd"), "adaptive", check_adaptive_drop),
    Experiment("qp_vs_heuristic", "allocator", ("qp", "heuristic"), "qp", check_qp_vs_heuristic),
    Experiment("terrain_transition", "controller", ("adaptive",), "adaptive", check_terrain_transition),
    Experiment(
        "heavy_join",
        "controller",
        ("adaptive",),
        "adaptive",
        check_heavy_join,
        kind_scenarios=(("pusher", "heavy_join_pusher"),),
    ),
)
