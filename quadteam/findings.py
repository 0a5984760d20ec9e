"""The paper's four findings (section IV) as checks on the metrics of runs, and the runs that test them.

Each :class:`Experiment` names a built-in scenario and the variants to run (``--vary`` values); its ``check``
reads the variants' reports and returns the :class:`Finding` lines, each with the measured numbers and whether
the paper's claim holds. ``scripts/reproduce.py`` runs them and asserts the findings.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from quadteam.report import Report


@dataclass(frozen=True, slots=True)
class Finding:
    """One claim of the paper, the numbers measured, and whether they bear it out."""

    claim: str
    measured: str
    holds: bool


def _phase(report: Report, name: str) -> float:
    match = next((p for p in report.phases if p.name == name), None)
    if match is None:
        raise KeyError(f"{report.out_dir}: no phase {name!r} (phases: {[p.name for p in report.phases]})")
    return match.mean_position_error_m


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
    ]  # fmt: skip


def check_terrain_transition(reports: Mapping[str, Report]) -> list[Finding]:
    report = reports["adaptive"]
    hardwood = _phase(report, "object mu 0.3")
    grass = max(p.mean_position_error_m for p in report.phases if p.name.startswith("object mu 0.8"))
    final = report.metrics.final_position_error_m
    return [
        Finding("error on grass larger than on hardwood (mean position error)",
                f"{grass:.3f} m vs {hardwood:.3f} m", grass > hardwood),
        Finding("recovered by the end: final error below the grass-phase mean",
                f"{final:.3f} m vs {grass:.3f} m", final < grass),
    ]  # fmt: skip


def check_heavy_join(reports: Mapping[str, Report]) -> list[Finding]:
    report = reports["adaptive"]
    joined = [r for r in report.metrics.robots if r.joined_at and r.joined_at > 0]
    if not joined:
        return [Finding("a robot joins at run time", "none joined", False)]
    rid = joined[0].id
    before, after = _phase(report, f"5 s before {rid} joins"), _phase(report, f"last 5 s ({rid} in)")
    return [
        Finding(f"error in the last 5 s smaller than in the 5 s before {rid} joins",
                f"{after:.3f} m vs {before:.3f} m", after < before),
    ]  # fmt: skip


def check_no_falls(reports: Mapping[str, Report], method: str) -> Finding:
    falls = reports[method].metrics.falls
    return Finding(f"{method}: no robot falls", f"{falls} falls", falls == 0)


@dataclass(frozen=True, slots=True)
class Experiment:
    """A scenario, the option varied and its values; ``method`` is the paper's method among them."""

    scenario: str
    option: str
    values: tuple[str, ...]
    method: str
    check: Callable[[Mapping[str, Report]], list[Finding]]

    def findings(self, reports: Mapping[str, Report]) -> list[Finding]:
        return [*self.check(reports), check_no_falls(reports, self.method)]


EXPERIMENTS = (
    Experiment("adaptive_drop", "controller", ("adaptive", "pd"), "adaptive", check_adaptive_drop),
    Experiment("qp_vs_heuristic", "allocator", ("qp", "heuristic"), "qp", check_qp_vs_heuristic),
    Experiment("terrain_transition", "controller", ("adaptive",), "adaptive", check_terrain_transition),
    Experiment("heavy_join", "controller", ("adaptive",), "adaptive", check_heavy_join),
)
