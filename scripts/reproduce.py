"""Run the paper's four experiments (section IV) and check its findings on their metrics.

    python scripts/reproduce.py [--robots a1|pusher] [--seeds K ...] [--out runs/reproduce] [--only NAME ...]
                                [--jobs N]

Each experiment runs its variants with ``quadteam compare`` logic into
``OUT/<experiment>/seed-<k>/<variant>/`` (a full report each; an experiment may run a variant of its scenario
tuned to the robot kind, e.g. ``heavy_join_pusher``) and writes ``OUT/<experiment>/seed-<k>/summary.md``.
``--seeds`` (default 0) runs each on variants of its scenario (``scenarios.variants``: seed 0 is the scenario
as written, seed k > 0 the same task with the object's mass, COM, friction, loads and the robots' starts
drawn again; the variant's file is ``OUT/<experiment>/seed-<k>.toml``). ``OUT/findings.md`` lists every claim
with the numbers measured on each seed. Every run of every experiment and seed is one batch, ``--jobs`` runs
at a time (``quadteam.team.batch``). Exits 1 when any claim does not hold on any seed, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from protocol.process import interrupt_on_stop_signal
from protocol.scenario import Scenario, load_scenario, scenario_toml
from quadteam.report.compare import Prepared, Variation, comparison_jobs, finish_comparison
from quadteam.report.findings import EXPERIMENTS, Experiment, Finding
from quadteam.team.batch import RunOutcome, add_jobs_arg, run_batch
from quadteam.team.run import RunFailed, RunOptions
from robot_agent.kinds import KIND_NAMES
from scenarios import resolve
from scenarios.variants import variant


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--robots", choices=KIND_NAMES, default="a1", help="robot kind (default: a1)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="scenario variants (default: 0)")
    parser.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="output folder")
    names = [e.scenario for e in EXPERIMENTS]
    parser.add_argument("--only", nargs="+", choices=names, default=names, help="run only these experiments")
    add_jobs_arg(parser)
    args = parser.parse_args(argv)
    if any(k < 0 for k in args.seeds) or len(set(args.seeds)) != len(args.seeds):
        parser.error(f"--seeds: distinct integers >= 0, got {args.seeds}")
    interrupt_on_stop_signal()
    try:
        return _reproduce(args)
    except RunFailed as exc:
        print(f"run failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted: the teams were stopped", file=sys.stderr)
        return 130


def _reproduce(args: argparse.Namespace) -> int:
    seeds = ", ".join(map(str, args.seeds))
    lines = [f"# The paper's findings, reproduced with `{args.robots}` robots on seeds {seeds}", ""]
    # every run is prepared (and its variant file written) before the first one starts
    plan: list[tuple[Experiment, Scenario, list[tuple[Scenario, Path, list[Prepared]]]]] = []
    for experiment in (e for e in EXPERIMENTS if e.scenario in args.only):
        source = experiment.scenario_for(args.robots)
        written = load_scenario(resolve(source))
        out = args.out / experiment.scenario
        by_seed = []
        for k in args.seeds:
            scenario, variant_source = variant(written, k), source
            if k > 0:
                out.mkdir(parents=True, exist_ok=True)
                variant_source = str(out / f"seed-{k}.toml")
                comment = f"# variant {k} of {source} (scenarios/variants.py)"
                Path(variant_source).write_text(scenario_toml(scenario, comment))
            options = RunOptions(robots=args.robots, progress=False)
            variation = Variation(experiment.option, experiment.values)
            seed_dir = out / f"seed-{k}"
            by_seed.append(
                (
                    scenario,
                    seed_dir,
                    comparison_jobs(scenario, variant_source, options, [variation], seed_dir),
                )
            )
        plan.append((experiment, written, by_seed))
    jobs = [p.job for _, _, by_seed in plan for _, _, prepared in by_seed for p in prepared]

    def done(finished: int, outcome: RunOutcome) -> None:
        print(
            f"{finished} of {len(jobs)} runs done ({outcome.job.out_dir} {outcome.verdict})",
            file=sys.stderr,
            flush=True,
        )

    outcomes = iter(run_batch(jobs, args.jobs, done))
    failed = 0
    for experiment, written, by_seed in plan:
        findings: list[list[Finding]] = []
        for scenario, seed_dir, prepared in by_seed:
            results = finish_comparison(scenario, prepared, [next(outcomes) for _ in prepared], seed_dir)
            findings.append(experiment.findings({v.settings[0][1]: report for v, report in results}))
        header = " | ".join(f"seed {k}" for k in args.seeds)
        lines += [
            f"## {written.name}",
            "",
            f"| claim | {header} | holds |",
            "|---|" + "---|" * (len(args.seeds) + 1),
        ]
        for i, claim in enumerate(f.claim for f in findings[0]):
            cells = [f"{found[i].measured}{'' if found[i].holds else ' (**no**)'}" for found in findings]
            holds = all(found[i].holds for found in findings)
            lines.append(f"| {claim} | {' | '.join(cells)} | {'yes' if holds else '**no**'} |")
            failed += not holds
        lines.append("")
        (args.out / "findings.md").write_text("\n".join(lines))
        print("\n".join(lines[-len(findings[0]) - 4 :]), flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
