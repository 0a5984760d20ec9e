"""A run's report, regenerated from its folder: ``metrics.json``, ``summary.md`` and the PNG plots.

The folder holds ``run.mcap`` (everything that crossed the wire) and ``scenario.toml`` (the scenario's text,
written by ``quadteam run`` for files and built-ins alike). ``write_report`` reads both and writes:

- ``metrics.json``: the run's metrics plus ``phases`` (see :mod:`quadteam.report.phases`) and the ``variant``
  (controller, allocator, robot kind) read from the log;
- ``summary.md``: the same figures as tables, with the plots embedded;
- ``path.png``, ``errors.png``, ``allocation.png``, ``estimates.png`` (see :mod:`quadteam.report.plots`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from protocol.messages import EventKind
from protocol.scenario import Scenario, load_scenario, scenario_toml
from quadteam.recording.runlog import RunLog, read_run_log
from quadteam.report.metrics import GoalRecord, RunMetrics, TrackingSeries, metrics_of, write_json
from quadteam.report.phases import Phase, run_phases
from quadteam.report.plots import (
    Marker,
    event_markers,
    plot_allocation,
    plot_errors,
    plot_estimates,
    plot_faces,
    plot_path,
)
from quadteam.report.shortfall import team_shortfall

LOG_NAME = "run.mcap"
SCENARIO_NAME = "scenario.toml"
PLOTS = ("path.png", "errors.png", "allocation.png", "estimates.png")
FACES_PLOT = "faces.png"
"""drawn only for a run in which the coordinator sent robots to another face"""
INTERRUPTED = "interrupted at"


class ReportError(Exception):
    """A run folder cannot be reported on; the message names the missing or broken file."""


@dataclass(frozen=True, slots=True)
class Report:
    """What a report holds: the metrics, the phases, the variant, and where the files went."""

    metrics: RunMetrics
    phases: tuple[Phase, ...]
    variant: dict[str, str]
    out_dir: Path
    series: TrackingSeries
    markers: tuple[Marker, ...]
    problems: tuple[str, ...] = ()
    """what makes the run a failure or its figures partial (no team, interrupted): the summary's top"""

    @property
    def failed(self) -> bool:
        """Whether the run failed for want of its team (``quadteam.report.shortfall``)."""
        return any(not p.startswith(INTERRUPTED) for p in self.problems)

    def to_json(self) -> dict[str, Any]:
        return {
            **self.metrics.to_json(),
            "variant": self.variant,
            "phases": [p.to_json() for p in self.phases],
            "problems": list(self.problems),
        }


def save_scenario(out_dir: Path, scenario: Scenario, source: str, cuts: Sequence[str] = ()) -> Path:
    """Write the scenario a run uses to the run folder's ``scenario.toml`` and return its path: the team's
    processes start on it and the report can be redone from it. ``scenario`` is the one that runs (the
    ``--seed`` and ``--duration`` applied), ``source`` the file or name it came from and ``cuts`` what the
    duration left out of it (``protocol.scenario.cut_notes``), both said in comments on top."""
    path = out_dir / SCENARIO_NAME
    header = [f"# {source}, as this run used it", *(f"# cut by --duration: {note}" for note in cuts)]
    path.write_text(scenario_toml(scenario, "\n".join(header)))
    return path


def run_paths(log_or_dir: Path) -> tuple[Path, Path]:
    """(log, folder) for a run folder or a ``run.mcap`` path; ReportError when the log is not there."""
    log = log_or_dir / LOG_NAME if log_or_dir.is_dir() else log_or_dir
    if not log.is_file():
        raise ReportError(f"{log}: no such file (expected a run folder or its {LOG_NAME})")
    return log, log.parent


def load_run_scenario(out_dir: Path, scenario: Scenario | None = None) -> Scenario:
    """The scenario of the run in ``out_dir``: ``scenario`` if given, else the folder's ``scenario.toml``."""
    if scenario is not None:
        return scenario
    path = out_dir / SCENARIO_NAME
    if not path.is_file():
        raise ReportError(f"{path}: missing; the report needs the scenario the run used")
    return load_scenario(path)


def _written_metrics(out_dir: Path) -> dict[str, Any]:
    """The run folder's ``metrics.json`` as it is (an empty dict when there is none yet)."""
    path = out_dir / "metrics.json"
    if not path.is_file():
        return {}
    try:
        written = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ReportError(f"{path}: cannot read the report it would replace ({exc}); remove it") from None
    if not isinstance(written, dict):
        raise ReportError(f"{path}: not a JSON object; remove it")
    return written


def variant_of(run: RunLog) -> dict[str, str]:
    return {
        "controller": run.controller,
        "allocator": run.allocator,
        "robots": ",".join(run.robot_kinds) or "none",
    }


def write_report(
    log_or_dir: Path,
    scenario: Scenario | None = None,
    wall_time_s: float | None = None,
    plots: bool = True,
    why: Mapping[str, str] | None = None,
    interrupted: bool = False,
) -> Report:
    """Regenerate the report of a run folder (or of the folder holding the given ``run.mcap``).

    ``scenario``: the scenario as run (with its overrides); by default the folder's ``scenario.toml``.
    ``plots``: False leaves out the PNG plots (a third of the report's time; the benchmark needs none).
    ``why``: what the launcher knows of robots that never joined (their agent died); ``interrupted``: the run
    was stopped before its end, so the figures cover what was recorded.
    """
    log_path, out = run_paths(log_or_dir)
    scenario = load_run_scenario(out, scenario)
    run = read_run_log(log_path)
    metrics = metrics_of(scenario, run.messages, wall_time_s)
    series = run.tracking(scenario)
    phases = tuple(run_phases(scenario, series, run))
    markers = tuple(event_markers(run, phases))
    problems = []
    if interrupted:
        problems.append(f"{INTERRUPTED} {metrics.sim_time_s:.2f} s of {scenario.duration_s:g} s simulated: "
                        "the figures cover what was recorded")  # fmt: skip
    if (shortfall := team_shortfall(scenario, metrics.robots, metrics.events, why)) is not None:
        problems.append(f"failed: {shortfall}")
    report = Report(metrics, phases, variant_of(run), out, series, markers, tuple(problems))
    # what only the process that ran the team knew (departed_processes) is kept
    write_json(out / "metrics.json", {**_written_metrics(out), **report.to_json()})
    title = f"{scenario.name}: {report.variant['controller']} / {report.variant['allocator']}"
    if plots and len(series.t):
        plot_path(scenario, run, series, out / "path.png", f"{title}: path seen from above")
        plot_errors(series, markers, out / "errors.png", f"{title}: tracking error of p")
    if plots and run.coordinator:
        plot_allocation(run, markers, out / "allocation.png", f"{title}: allocation per robot")
        if metrics.face_changes:  # a team that kept its faces gets no plot of them
            plot_faces(run, markers, out / FACES_PLOT, f"{title}: faces the robots push on")
        plot_estimates(scenario, run, markers, out / "estimates.png", f"{title}: parameter estimates")
    (out / "summary.md").write_text(summary_markdown(scenario, report))
    return report


def end_of_run(metrics: RunMetrics, out_dir: Path, cuts: Sequence[str] = ()) -> str:
    """The few lines ``quadteam run`` ends with: the headline figures, what ``--duration`` cut
    (``protocol.scenario.cut_notes``), and where the report is."""
    m = metrics
    lines = [
        f"{m.scenario}: {len(m.robots)} robots, {_f(m.sim_time_s, 1)} s simulated in "
        f"{_f(m.wall_time_s, 1)} s (real-time factor {_f(m.real_time_factor, 2)})",
        f"position error: final {_f(m.final_position_error_m)} m, RMSE {_f(m.position_rmse_m)} m, "
        f"max {_f(m.max_position_error_m)} m; yaw RMSE {_f(m.yaw_rmse_rad)} rad",
        f"{m.contact_losses} contact losses, {m.falls} falls, {m.missed_deadlines} missed deadlines",
    ]
    lines += [f"cut by --duration: {note}" for note in cuts]
    lines.append(f"report: {out_dir / 'summary.md'} (every figure: {out_dir / 'metrics.json'}, or --json)")
    return "\n".join(lines)


def _f(value: float | None, digits: int = 3) -> str:
    """A number for a table; n/a for none or NaN."""
    return "n/a" if value is None or math.isnan(value) else f"{value:.{digits}f}"


def _pct(fraction: float) -> str:
    """A fraction as a percentage for a table; n/a for NaN."""
    return "n/a" if math.isnan(fraction) else f"{100 * fraction:.0f} %"


def metrics_rows(metrics: RunMetrics) -> list[tuple[str, str]]:
    """The figures a person reads first, as (label, value) rows."""
    settled = metrics.settle_time_s is not None
    bumps = metrics.obstacle_touches_by
    course = [("obstacle touches (object, robots)", f"{bumps[0]}, {bumps[1]}")] if metrics.obstacles else []
    return [
        *goal_rows(metrics.goal),
        ("position RMSE (m)", _f(metrics.position_rmse_m)),
        ("final position error (m)", _f(metrics.final_position_error_m)),
        ("max position error (m)", _f(metrics.max_position_error_m)),
        ("yaw RMSE (rad)", _f(metrics.yaw_rmse_rad)),
        ("final yaw error (rad)", _f(metrics.final_yaw_error_rad)),
        ("settled after the path's end (s)", _f(metrics.settle_time_s, 1) if settled else "never"),
        ("final speed (m/s)", _f(metrics.final_speed_mps)),
        ("face changes", str(len(metrics.face_changes))),
        ("steering by yaw (spells)", str(len(metrics.steering))),
        ("body touches (while changing face)", f"{len(metrics.touches)} ({metrics.touches_changing_face})"),
        *course,
        ("contact losses", str(metrics.contact_losses)),
        ("falls", str(metrics.falls)),
        ("missed deadlines", str(metrics.missed_deadlines)),
        ("rejected messages", str(metrics.rejected_messages)),
        ("simulated time (s)", _f(metrics.sim_time_s, 1)),
        ("wall time (s)", _f(metrics.wall_time_s, 1)),
        ("real-time factor", _f(metrics.real_time_factor, 2)),
    ]


def goal_rows(goal: GoalRecord | None) -> list[tuple[str, str]]:
    """A goal run's figures (none for a run with a given trajectory)."""
    if goal is None:
        return []
    tol_m, tol_rad = goal.tolerance
    if goal.reached:
        outcome = f"yes, at {goal.reached_at_s:.1f} s"
    elif goal.reached_at_s is not None:
        outcome = f"no (within tolerance from {goal.reached_at_s:.1f} s, but late, moving or touching)"
    else:
        outcome = "no"
    ratio = goal.path_length_m / goal.straight_m if goal.straight_m > 0 else math.nan
    completion = _f(goal.completion_s, 1) if goal.completion_s is not None else "n/a"
    return [
        (f"goal reached (within {tol_m:g} m, {tol_rad:g} rad, by {goal.time_limit_s:g} s)", outcome),
        ("distance from the goal at the end (m, rad)",
         f"{_f(goal.final_position_error_m)}, {_f(goal.final_yaw_error_rad)}"),
        ("completion time, planned time (s)", f"{completion}, {_f(goal.planned_s, 1)}"),
        ("planned path, straight line (m)", f"{_f(goal.path_length_m, 2)}, {_f(goal.straight_m, 2)} "
         f"(x {_f(ratio, 2)})"),
        ("replans", str(goal.replans)),
    ]  # fmt: skip


def phases_table(phases: tuple[Phase, ...]) -> list[str]:
    if not phases:
        return []
    lines = [
        "| phase | from (s) | to (s) | position RMSE (m) | mean position error (m) | max position error (m) "
        "| yaw RMSE (rad) | robots at force limit |",
        "|---|---|---|---|---|---|---|---|",
    ]
    spans = set()
    for p in phases:
        # the 5 s window of a join 5 s from the start (or the end) spans its whole side: one row for both
        if (p.start_s, p.end_s) in spans:
            continue
        spans.add((p.start_s, p.end_s))
        lines.append(
            f"| {p.name} | {p.start_s:.1f} | {p.end_s:.1f} | {_f(p.position_rmse_m)} "
            f"| {_f(p.mean_position_error_m)} | {_f(p.max_position_error_m)} | {_f(p.yaw_rmse_rad)} "
            f"| {_pct(p.force_limited_fraction)} |"
        )
    return lines


def summary_markdown(scenario: Scenario, report: Report) -> str:
    """``summary.md``: the run's figures as tables, its events, and its plots."""
    m, v = report.metrics, report.variant
    lines = [
        f"# {scenario.name}",
        "",
        *(f"**{p[0].upper()}{p[1:]}.**\n" for p in report.problems),
        f"Controller `{v['controller']}`, allocator `{v['allocator']}`, robots `{v['robots']}`, "
        f"seed {m.seed}, object {scenario.object.mass_kg:g} kg.",
        "",
        "| metric | value |",
        "|---|---|",
        *(f"| {label} | {value} |" for label, value in metrics_rows(m)),
        "",
    ]
    if report.phases:
        lines += ["## Phases", "", *phases_table(report.phases), ""]
    lines += ["## Robots", "", "| robot | kind | joined (s) | left (s) |", "|---|---|---|---|"]
    lines += [f"| {r.id} | {r.kind} | {_f(r.joined_at, 2)} | {_f(r.left_at, 2)} |" for r in m.robots]
    if m.face_changes:
        lines += ["", "## Face changes", "", "| t (s) | robot | from | to | transit (s) |"]
        lines.append("|---|---|---|---|---|")
        lines += [f"| {c.at_s:.2f} | {c.robot} | {c.from_face} | {c.to_face} | "
                  f"{_f(c.transit_s, 1) if c.transit_s is not None else 'did not arrive'} |"
                  for c in m.face_changes]  # fmt: skip
    if m.steering:
        lines += ["", "## Steering by yaw", "",
                  "No face change could give the push across: the reference yaw was turned toward the path.",
                  "", "| from (s) | to (s) | largest turn (rad) |", "|---|---|---|"]  # fmt: skip
        lines += [f"| {c.start_s:.2f} | {_f(c.end_s, 2) if c.end_s is not None else 'the end'} "
                  f"| {c.peak_rad:+.3f} |" for c in m.steering]  # fmt: skip
    if m.touches:
        lines += ["", "## Body touches", "", "What touched the object other than a push plate.", ""]
        lines += ["| t (s) | robot | its mode | changing face | part |", "|---|---|---|---|---|"]
        lines += [f"| {c.at_s:.2f} | {c.robot} | {c.mode} | {'yes' if c.changing_face else 'no'} | {c.part} |"
                  for c in m.touches]  # fmt: skip
    if m.obstacle_touches:
        lines += ["", "## Obstacle touches", "", "| t (s) | what | obstacle |", "|---|---|---|"]
        lines += [f"| {c.at_s:.2f} | {c.who} | {c.obstacle} |" for c in m.obstacle_touches]
    # touches have their tables
    hidden = (EventKind.STARTED, EventKind.RUN_END, EventKind.ROBOT_TOUCHED, EventKind.OBSTACLE_TOUCHED)
    shown = [e for e in m.events if e["kind"] not in hidden]
    if shown:
        lines += ["", "## Events", "", "| t (s) | event | subject | detail |", "|---|---|---|---|"]
        lines += [f"| {e['t']:.2f} | {e['kind']} | {e['subject']} | {e['detail']} |" for e in shown]
    if (report.out_dir / "video.mp4").is_file():
        lines += ["", "## Video", "", "[video.mp4](video.mp4): the run as the simulator rendered it"]
    lines += ["", "## Plots", ""]
    lines += [f"![{name}]({name})" for name in (*PLOTS, FACES_PLOT) if (report.out_dir / name).is_file()]
    return "\n".join(lines) + "\n"
