"""Run the paper's four experiments (section IV) and check its findings on their metrics.

    python scripts/reproduce.py [--robots a1|pusher] [--out runs/reproduce] [--only NAME ...]

Each experiment runs its variants with ``quadteam compare`` logic into ``OUT/<experiment>/<variant>/`` (a
full report each; an experiment may run a variant of its scenario tuned to the robot kind, e.g.
``heavy_join_pusher``) and writes ``OUT/<experiment>/summary.md``; ``OUT/findings.md`` lists every claim with
the numbers measured. Exits 1 when any claim does not hold, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from protocol.scenario import load_scenario
from quadteam.compare import Variation, run_comparison
from quadteam.findings import EXPERIMENTS, Finding
from quadteam.run import ROBOT_KINDS, RunOptions


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--robots", choices=ROBOT_KINDS, default="a1", help="robot kind (default: a1)")
    parser.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="output folder")
    names = [e.scenario for e in EXPERIMENTS]
    parser.add_argument("--only", nargs="+", choices=names, default=names, help="run only these experiments")
    args = parser.parse_args(argv)
    lines = [f"# The paper's findings, reproduced with `{args.robots}` robots", ""]
    failed = 0
    for experiment in (e for e in EXPERIMENTS if e.scenario in args.only):
        source = experiment.scenario_for(args.robots)
        scenario = load_scenario(source)
        variation = Variation(experiment.option, experiment.values)
        options = RunOptions(robots=args.robots, progress=False)
        results = run_comparison(scenario, source, options, [variation], args.out / experiment.scenario)
        reports = {variant.settings[0][1]: report for variant, report in results}
        findings: list[Finding] = experiment.findings(reports)
        lines += [f"## {scenario.name}", "", "| claim | measured | holds |", "|---|---|---|"]
        lines += [f"| {f.claim} | {f.measured} | {'yes' if f.holds else '**no**'} |" for f in findings]
        lines.append("")
        failed += sum(not f.holds for f in findings)
        (args.out / "findings.md").write_text("\n".join(lines))
        print("\n".join(lines[-len(findings) - 4 :]), flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
