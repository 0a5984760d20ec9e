"""``quadteam compare``: run variants of one scenario and report them side by side.

``--vary NAME=V1,V2`` (repeatable; several give every combination) names a run option and its values. Each
variant runs as a ``quadteam run`` of its own (:mod:`quadteam.team.batch`, ``jobs`` at a time) into
``DIR/<variant>/`` (a full run report); ``DIR/summary.md`` then holds one table with a column per variant,
and ``DIR/errors.png`` and ``DIR/paths.png`` overlay the variants' tracking errors and paths.

A comparison stopped by a signal (Ctrl-C, SIGTERM) stops its teams and still writes these files, for the
variants whose runs had finished: ``summary.md`` says first that it was interrupted and names the variants
that did not finish (stopped mid-way or never started) and any that finished but failed.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from protocol.errors import FieldError
from protocol.scenario import Scenario
from quadteam.report.metrics import write_json
from quadteam.report.plots import plot_compare_errors, plot_compare_paths
from quadteam.report.runs import COMPARISON
from quadteam.report.summary import Report, metrics_rows, write_report
from quadteam.team.batch import BatchInterrupted, RunJob, RunOutcome, outcomes_by_job, run_batch
from quadteam.team.run import RunFailed, RunInterrupted, RunOptions
from simulator.lockstep import Lockstep

log = logging.getLogger("quadteam")

# the run options a comparison may vary, and how each value is parsed
VARIABLE: dict[str, Callable[[str], object]] = {
    "controller": str,
    "allocator": str,
    "robots": str,
    "seed": int,
    "duration": float,
    "lockstep": Lockstep,
}


@dataclass(frozen=True, slots=True)
class Variation:
    """One ``--vary`` flag: a run option and the values it takes (at least one, no repeats)."""

    option: str
    values: tuple[str, ...]

    def __post_init__(self) -> None:
        if self.option not in VARIABLE:
            raise FieldError("--vary", f"unknown option {self.option!r} (valid: {', '.join(VARIABLE)})")
        if not self.values or any(not v for v in self.values):
            raise FieldError(f"--vary {self.option}", f"needs comma-separated values, got {self.values!r}")
        if len(set(self.values)) != len(self.values):
            raise FieldError(f"--vary {self.option}", f"repeated value in {list(self.values)}")
        for value in self.values:
            try:
                VARIABLE[self.option](value)
            except ValueError:
                raise FieldError(f"--vary {self.option}", f"{value!r} is not a valid value") from None

    @staticmethod
    def parse(text: str) -> Variation:
        """``NAME=V1,V2,...`` as a Variation; ValueError naming what is wrong."""
        option, sep, values = text.partition("=")
        if not sep:
            raise FieldError("--vary", f"expected NAME=V1,V2 (e.g. controller=adaptive,pd), got {text!r}")
        return Variation(option.strip(), tuple(v.strip() for v in values.split(",")))


@dataclass(frozen=True, slots=True)
class Variant:
    """One combination of values: ((option, value), ...)."""

    settings: tuple[tuple[str, str], ...]

    @property
    def name(self) -> str:
        """The folder name and column title, e.g. ``controller-pd`` or ``controller-pd_robots-a1``."""
        return "_".join(f"{option}-{value}" for option, value in self.settings)

    def apply(self, scenario: Scenario, options: RunOptions, out_dir: Path) -> tuple[Scenario, RunOptions]:
        """The scenario and run options of this variant, running into ``out_dir / name``."""
        values = {option: VARIABLE[option](value) for option, value in self.settings}
        scenario = scenario.with_overrides(
            seed=values.pop("seed", None), duration_s=values.pop("duration", None)
        )
        return scenario, dataclasses.replace(options, out_dir=out_dir / self.name, **values)


def variants(variations: Sequence[Variation]) -> list[Variant]:
    """Every combination of the variations' values, in the order given."""
    options = [v.option for v in variations]
    if len(set(options)) != len(options):
        raise FieldError("--vary", f"an option is given twice in {options}")
    combos = itertools.product(*(v.values for v in variations))
    return [Variant(tuple(zip(options, combo, strict=True))) for combo in combos]


class Prepared(NamedTuple):
    """One variant ready to run: its scenario as it will run and its batch job."""

    variant: Variant
    scenario: Scenario
    job: RunJob


def comparison_jobs(
    scenario: Scenario, source: str, options: RunOptions, variations: Sequence[Variation], out_dir: Path
) -> list[Prepared]:
    """Every variant of ``scenario`` (read from ``source``, then overridden) as a run into ``out_dir``; each
    variant's options are checked here, before the first one runs for minutes."""
    prepared = []
    for variant in variants(variations):
        variant_scenario, variant_options = variant.apply(scenario, options, out_dir)
        # the seed and duration as they run, whether they came from the flags or the variant
        job = RunJob(source, dataclasses.replace(variant_options, progress=False),
                     seed=variant_scenario.seed, duration_s=variant_scenario.duration_s)  # fmt: skip
        prepared.append(Prepared(variant, variant_scenario, job))
    return prepared


def finish_comparison(
    scenario: Scenario, prepared: Sequence[Prepared], outcomes: Sequence[RunOutcome], out_dir: Path
) -> list[tuple[Variant, Report]]:
    """The comparison of the finished variants; RunFailed naming the first variant that failed."""
    for p, outcome in zip(prepared, outcomes, strict=True):
        if not outcome.ok:
            raise RunFailed(f"variant {p.variant.name}: {outcome.error} (see {p.job.out_dir}/logs)")
    results = [(p.variant, write_report(p.job.out_dir, p.scenario)) for p in prepared]
    write_comparison(scenario, results, out_dir)
    return results


def run_comparison(
    scenario: Scenario,
    source: str,
    options: RunOptions,
    variations: Sequence[Variation],
    out_dir: Path,
    jobs: int = 1,
) -> list[tuple[Variant, Report]]:
    """Run every variant, ``jobs`` at a time, then write the comparison; RunFailed when a variant failed.

    With one run at a time and ``options.progress``, each run's progress line shows. A stop signal
    (KeyboardInterrupt) stops the teams, writes the comparison of the variants that finished, then raises
    RunInterrupted naming ``summary.md`` and how many variants finished.
    """
    prepared = comparison_jobs(scenario, source, options, variations, out_dir)
    names = {p.job.out_dir: p.variant.name for p in prepared}

    def done(finished: int, outcome: RunOutcome) -> None:
        name = names[outcome.job.out_dir]
        log.info("%d of %d variants done: %s %s", finished, len(prepared), name, outcome.verdict)

    try:
        outcomes: Sequence[RunOutcome] = run_batch(
            [p.job for p in prepared], jobs, done, show_progress=options.progress
        )
    except BatchInterrupted as stopped:
        if len(stopped.outcomes) < len(prepared):
            raise interrupted_comparison(scenario, prepared, stopped.outcomes, out_dir) from None
        outcomes = stopped.outcomes  # the stop came once every run had ended: it cut nothing
    return finish_comparison(scenario, prepared, outcomes, out_dir)


def interrupted_comparison(
    scenario: Scenario, prepared: Sequence[Prepared], outcomes: Sequence[RunOutcome], out_dir: Path
) -> RunInterrupted:
    """Write the comparison of the variants that ran (``outcomes``: the runs that finished); the
    RunInterrupted that names it and says how many of the variants finished."""
    results, unfinished, failed = [], [], []
    for p, outcome in zip(prepared, outcomes_by_job([p.job for p in prepared], outcomes), strict=True):
        if outcome is None:
            unfinished.append(p.variant.name)
        elif not outcome.ok:
            failed.append((p.variant.name, str(outcome.error)))
        else:
            results.append((p.variant, write_report(p.job.out_dir, p.scenario)))
    summary = write_comparison(scenario, results, out_dir, unfinished, failed)
    return RunInterrupted(
        f"{len(prepared) - len(unfinished)} of {len(prepared)} variants finished "
        f"(not finished: {', '.join(unfinished)}); partial comparison: {summary}"
    )


def write_comparison(
    scenario: Scenario,
    results: Sequence[tuple[Variant, Report]],
    out_dir: Path,
    unfinished: Sequence[str] = (),
    failed: Sequence[tuple[str, str]] = (),
) -> Path:
    """``summary.md`` (one column per variant), ``comparison.json``, ``errors.png`` and ``paths.png``.

    ``unfinished``: the variants of an interrupted comparison that did not finish; ``summary.md`` then says
    first that it was interrupted, naming them and the ``failed`` ones ((name, error): finished, failed).
    Neither is in the table nor in ``comparison.json``.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    names = [variant.name for variant, _ in results]
    series = [(variant.name, report.series) for variant, report in results]
    if results:  # an interrupted comparison may have none
        title = f"{scenario.name}: tracking error by variant"
        plot_compare_errors(series, results[0][1].markers, out_dir / "errors.png", title)
        plot_compare_paths(scenario, series, out_dir / "paths.png", f"{scenario.name}: paths of p by variant")
    rows = [metrics_rows(report.metrics) for _, report in results]
    lines = [f"# {scenario.name}: comparison", ""]
    if unfinished:
        done = len(results) + len(failed)
        note = f"**Interrupted**: {done} of {done + len(unfinished)} variants finished; not finished: "
        note += ", ".join(f"`{n}`" for n in unfinished) + "."
        if failed:
            note += " Finished but failed: " + ", ".join(f"`{n}` ({error})" for n, error in failed) + "."
        lines += [note, ""]
    lines += [
        "| metric | " + " | ".join(f"`{n}`" for n in names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for i, (label, _value) in enumerate(rows[0] if rows else []):
        lines.append(f"| {label} | " + " | ".join(r[i][1] for r in rows) + " |")
    phase_names = list(dict.fromkeys(p.name for _, report in results for p in report.phases))
    if phase_names:
        lines += ["", "Position RMSE (m) by phase:", ""]
        lines += ["| phase | " + " | ".join(f"`{n}`" for n in names) + " |", "|---|" + "---|" * len(names)]
        for phase in phase_names:
            cells = []
            for _, report in results:
                match = next((p for p in report.phases if p.name == phase), None)
                cells.append("-" if match is None else f"{match.position_rmse_m:.3f}")
            lines.append(f"| {phase} | " + " | ".join(cells) + " |")
    lines += ["", "Each variant's own report: " + ", ".join(f"[{n}]({n}/summary.md)" for n in names), ""]
    if results:
        lines += ["![errors.png](errors.png)", "![paths.png](paths.png)", ""]
    (out_dir / "summary.md").write_text("\n".join(lines))
    write_json(out_dir / COMPARISON, {variant.name: report.to_json() for variant, report in results})
    return out_dir / "summary.md"
