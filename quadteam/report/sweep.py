"""``quadteam sweep``: run the random scenarios of seeds S to S+N-1 and report how many the team got right.

Each seed's scenario comes from :mod:`quadteam.team.generator` (``DIR/scenarios/seed-<N>.toml``) and runs
as a ``quadteam run`` of its own (:mod:`quadteam.team.batch`) into ``DIR/seed-<N>/`` (a full run report),
``jobs`` runs at a time. Then:

- ``DIR/sweep.json``: ``success_rate``, ``median_final_position_error_m`` and ``scenarios``, one entry per
  seed (see :class:`SweepEntry`); strict JSON, a missing number is null;
- ``DIR/sweep.md``: the same as a table.

A sweep stopped by a signal (Ctrl-C, SIGTERM) stops its teams and still writes both files, for the seeds
whose runs had finished: ``interrupted`` is true and ``unfinished_seeds`` lists the others (stopped mid-way
or never started), which count neither as successes nor as failures; the success rate is over the finished
seeds.

A scenario succeeds when its final position error is within its kind's ``tracking_tolerance_m``
(``robot_agent/kinds.py``: 0.10 m for pushers, 0.15 m for A1s) and no robot fell. A sweep of courses
(``--obstacles N``: :mod:`quadteam.team.courses`) succeeds where the goal is reached
(``quadteam.report.metrics.GoalRecord.reached``: within tolerance by the time limit, at rest, the object
never touching an obstacle) and no robot fell; its table gives, as MAPush reports, the completion time
beside the planned time, and the planned path's length over the straight line, the replans and the
obstacle touches. The estimate errors are the run's (``quadteam.report.metrics.RunMetrics``), so a sweep
reads each run's ``metrics.json`` and never its log.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from protocol.errors import FieldError
from protocol.scenario import Scenario, load_scenario
from quadteam.report.metrics import AT_REST_MPS
from quadteam.team.batch import BatchInterrupted, RunJob, RunOutcome, outcomes_by_job, run_batch
from quadteam.team.generator import random_scenario
from quadteam.team.run import DEFAULT_KIND, RunInterrupted, RunOptions
from robot_agent.kinds import kind_figures
from simulator.touches import OBJECT_SUBJECT

ARRIVED_M, ARRIVED_RAD = 0.05, 0.05
"""how near its final desired pose an object must end, at rest (``AT_REST_MPS``), to have arrived (m, rad)"""
DRAW_POLL_S = 0.1
"""how often the courses' draws are looked at while they run, s of wall time"""


@dataclass(frozen=True, slots=True)
class GoalEntry:
    """How a course's run went to its goal (``quadteam.report.metrics.GoalRecord``); times s simulated."""

    reached: bool
    distance_m: float | None
    """from the goal at the end (the entry's final errors are from the plan's last desired pose)"""
    distance_rad: float | None
    completion_s: float | None
    """from the first plan's first motion to the goal (None: not reached)"""
    planned_s: float | None
    """how long the first plan moves"""
    path_ratio: float | None
    """the first plan's length over the straight line from start to goal"""
    replans: int
    object_touches: int
    """of an obstacle, by the object"""
    robot_touches: int
    """of an obstacle, by a robot"""

    @property
    def completion_ratio(self) -> float | None:
        """The completion time over the planned time (None: not reached)."""
        if self.completion_s is None or not self.planned_s:
            return None
        return self.completion_s / self.planned_s


@dataclass(frozen=True, slots=True)
class SweepEntry:
    """One seed's scenario and how its run went. A None number is one the run did not produce."""

    seed: int
    mass_kg: float
    """the object's mass, without loads"""
    mu: float
    """the largest friction coefficient of the terrain"""
    robots: int
    final_position_error_m: float | None
    position_rmse_m: float | None
    mass_estimate_error: float | None
    """(m_hat - m) / m at the end, m with the loads dropped by then"""
    friction_estimate_error: float | None
    """(Psi_hat[0] - mu m g) / (mu m g) at the end"""
    contact_losses: int
    falls: int
    success: bool
    error: str | None = None
    """why the run failed, when it did"""
    final_yaw_error_rad: float | None = None
    final_speed_mps: float | None = None
    face_changes: int = 0
    touches_changing_face: int = 0
    """body touches of the object by robots walking round to another face (``simulator.touches``)"""
    goal: GoalEntry | None = None
    """for a course (a scenario with a goal): how the run went there"""

    @property
    def arrived(self) -> bool:
        """At rest within ARRIVED_M and ARRIVED_RAD of the final pose, no fall."""
        return (
            self.falls == 0
            and self.final_position_error_m is not None
            and self.final_position_error_m <= ARRIVED_M
            and self.final_yaw_error_rad is not None
            and self.final_yaw_error_rad <= ARRIVED_RAD
            and self.final_speed_mps is not None
            and self.final_speed_mps <= AT_REST_MPS
        )

    def to_json(self) -> dict[str, Any]:
        out = {k: _strict(v) for k, v in dataclasses.asdict(self).items() if k != "goal"}
        if self.goal is not None:
            out["goal"] = {k: _strict(v) for k, v in dataclasses.asdict(self.goal).items()}
        return out


@dataclass(frozen=True, slots=True)
class SweepResult:
    """The entries of the seeds whose runs finished, the seeds that did not, and where the files went."""

    robots: str
    controller: str
    entries: tuple[SweepEntry, ...]
    out_dir: Path
    unfinished: tuple[int, ...] = ()
    """the seeds whose runs did not finish: the sweep was stopped first (empty unless it was interrupted)"""

    @property
    def interrupted(self) -> bool:
        return bool(self.unfinished)

    @property
    def success_rate(self) -> float:
        """The fraction of the finished scenarios that succeeded, in [0, 1]; NaN when none finished."""
        return sum(e.success for e in self.entries) / len(self.entries) if self.entries else math.nan

    @property
    def arrived_rate(self) -> float:
        """The fraction of the finished scenarios whose object arrived (``SweepEntry.arrived``); NaN: none."""
        return sum(e.arrived for e in self.entries) / len(self.entries) if self.entries else math.nan

    @property
    def median_final_position_error_m(self) -> float | None:
        errors = [e.final_position_error_m for e in self.entries if e.final_position_error_m is not None]
        return statistics.median(errors) if errors else None

    @property
    def courses(self) -> bool:
        """Whether the entries are courses (goals), not trajectories."""
        return any(e.goal is not None for e in self.entries)

    @property
    def median_completion_ratio(self) -> float | None:
        """Over the courses reached: the median of completion time over planned time."""
        ratios = [
            r for e in self.entries if e.goal is not None and (r := e.goal.completion_ratio) is not None
        ]
        return statistics.median(ratios) if ratios else None

    def to_json(self) -> dict[str, Any]:
        return {
            "robots": self.robots,
            "controller": self.controller,
            "success_error_m": kind_figures(self.robots).tracking_tolerance_m,
            "success_rate": _strict(self.success_rate),
            "arrived_rate": _strict(self.arrived_rate),
            "median_final_position_error_m": _strict(self.median_final_position_error_m),
            "median_completion_ratio": _strict(self.median_completion_ratio),
            "scenarios": [e.to_json() for e in self.entries],
            "interrupted": self.interrupted,
            "unfinished_seeds": list(self.unfinished),
        }


def _strict(value: object) -> object:
    """NaN and infinities as None: strict JSON has no such numbers."""
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _number(value: float | None) -> float | None:
    """A figure of ``metrics.json`` (null where there was none), None unless finite."""
    return None if value is None else _finite(float(value))


def evaluate(seed: int, scenario: Scenario, kind: str, run_dir: Path) -> SweepEntry:
    """The entry of one finished run in ``run_dir`` (its ``metrics.json``)."""
    metrics = json.loads((run_dir / "metrics.json").read_text())
    final = _finite(float(metrics["final_position_error_m"] or math.nan))
    falls = int(metrics["falls"])
    goal = _goal_entry(metrics)
    if goal is not None:
        success = goal.reached and falls == 0
    else:
        success = final is not None and final <= kind_figures(kind).tracking_tolerance_m and falls == 0
    return SweepEntry(
        seed=seed,
        mass_kg=scenario.object.mass_kg,
        mu=max(p.friction for p in scenario.terrain),
        robots=len(scenario.robots),
        final_position_error_m=final,
        position_rmse_m=_finite(float(metrics["position_rmse_m"] or math.nan)),
        mass_estimate_error=_number(metrics.get("mass_estimate_error")),
        friction_estimate_error=_number(metrics.get("friction_estimate_error")),
        contact_losses=int(metrics["contact_losses"]),
        falls=falls,
        success=success,
        final_yaw_error_rad=_finite(float(metrics["final_yaw_error_rad"] or math.nan)),
        final_speed_mps=_finite(float(metrics.get("final_speed_mps") or math.nan)),
        face_changes=len(metrics.get("face_changes", [])),
        touches_changing_face=sum(bool(t["changing_face"]) for t in metrics.get("touches", [])),
        goal=goal,
    )


def _goal_entry(metrics: dict[str, Any]) -> GoalEntry | None:
    """A course's figures from its run's ``metrics.json`` (None: the run had no goal)."""
    record = metrics.get("goal")
    if not record:
        return None
    straight = float(record["straight_m"] or math.nan)
    touches = metrics.get("obstacle_touches", [])
    by_object = sum(t["who"] == OBJECT_SUBJECT for t in touches)
    return GoalEntry(
        reached=bool(record["reached"]),
        distance_m=_finite(float(record["final_position_error_m"] or math.nan)),
        distance_rad=_finite(float(record["final_yaw_error_rad"] or math.nan)),
        completion_s=_finite(
            float(record["completion_s"] if record["completion_s"] is not None else math.nan)
        ),
        planned_s=_finite(float(record["planned_s"] if record["planned_s"] is not None else math.nan)),
        path_ratio=_finite(float(record["path_length_m"] or math.nan) / straight) if straight else None,
        replans=int(record["replans"]),
        object_touches=by_object,
        robot_touches=len(touches) - by_object,
    )


class _Progress:
    """``[####------] 3 of 10 done (seed 7 ok), elapsed 2m05s, ETA 4m52s`` on stderr."""

    def __init__(self, total: int) -> None:
        self.total = total
        self.wall0 = time.monotonic()

    def show(self, done: int, last: str = "") -> None:
        elapsed = time.monotonic() - self.wall0
        eta = f"{_clock(elapsed / done * (self.total - done))}" if done else "?"
        bar = "#" * round(20 * done / self.total) + "-" * (20 - round(20 * done / self.total))
        sys.stderr.write(f"[{bar}] {done} of {self.total} done{last}, elapsed {_clock(elapsed)}, ETA {eta}\n")
        sys.stderr.flush()


def _clock(seconds: float) -> str:
    minutes, rest = divmod(round(seconds), 60)
    return f"{minutes}m{rest:02d}s"


def sweep_seeds(first: int, count: int) -> list[int]:
    """Seeds ``first`` to ``first + count - 1``; ValueError naming the flag for a bad count or seed."""
    if count < 1:
        raise FieldError("--random", f"needs at least 1 scenario, got {count}")
    if first < 0:
        raise FieldError("--seed", f"must be >= 0, got {first}")
    return list(range(first, first + count))


def run_sweep(
    seeds: Sequence[int],
    options: RunOptions,
    out_dir: Path,
    duration_s: float | None = None,
    jobs: int = 1,
    obstacles: int = 0,
) -> SweepResult:
    """Run the random scenario of every seed (robots of ``options.robots``), ``jobs`` at a time, then write
    the sweep's files.

    ``obstacles``: 1-5 runs the random courses of that many obstacles (:mod:`quadteam.team.courses`), each
    drawn by a ``quadteam scenarios random`` process of its own (a process draws one course: the planner's
    random generator is seeded once per process); 0 runs the random trajectories.

    ``duration_s``: overrides every scenario's duration (s of simulated time), e.g. for a short check.
    ``options.progress``: with one run at a time, each run's progress line and log on stderr.
    A run that fails is an unsuccessful entry with its ``error``; the sweep goes on. A stop signal
    (KeyboardInterrupt) stops the teams, writes the files for the runs that finished, then raises
    RunInterrupted naming ``sweep.md`` and how many seeds finished.
    """
    kind = options.robots or DEFAULT_KIND
    kind_figures(kind)
    scenario_dir = out_dir / "scenarios"
    scenario_dir.mkdir(parents=True, exist_ok=True)
    # every scenario is drawn (and written) before the first one runs for minutes
    paths = [scenario_dir / f"seed-{seed}.toml" for seed in seeds]
    if obstacles:
        scenarios = draw_courses(seeds, kind, obstacles, paths, jobs)
    else:
        scenarios = []
        for seed, path in zip(seeds, paths, strict=True):
            generated = random_scenario(seed, kind)
            path.write_text(generated.text)
            scenarios.append(generated.scenario)
    drawn, batch = [], []
    for seed, path, scenario in zip(seeds, paths, scenarios, strict=True):
        drawn.append((seed, scenario.with_overrides(duration_s=duration_s)))
        # the drawn scenario names its kind
        run_dir = out_dir / f"seed-{seed}"
        run_options = dataclasses.replace(options, out_dir=run_dir, robots=None, progress=False)
        batch.append(RunJob(str(path), run_options, duration_s=duration_s))
    progress = _Progress(len(drawn))
    progress.show(0)

    def done(finished: int, outcome: RunOutcome) -> None:
        seed = drawn[batch.index(outcome.job)][0]
        progress.show(finished, f" (seed {seed} {outcome.verdict})")

    try:
        outcomes: Sequence[RunOutcome] = run_batch(batch, jobs, done, show_progress=options.progress)
    except BatchInterrupted as stopped:  # a stop that came once every run had ended cuts nothing
        outcomes = stopped.outcomes
    result = sweep_result(kind, options.controller, drawn, batch, outcomes, out_dir)
    write_sweep(result)
    if result.interrupted:
        raise RunInterrupted(
            f"{len(result.entries)} of {len(drawn)} seeds finished (not finished: "
            f"{', '.join(map(str, result.unfinished))}); partial sweep: {out_dir}/sweep.md"
        )
    return result


def draw_courses(
    seeds: Sequence[int], kind: str, obstacles: int, paths: Sequence[Path], jobs: int = 1
) -> list[Scenario]:
    """The course of each seed written to its path, each by a process of its own (OMPL is seeded once per
    process), ``jobs`` at a time, and read back in the seeds' order. FieldError naming the seed and the
    generator's last line when one could not be drawn; a stop (KeyboardInterrupt) or an error ends the
    draws still under way."""
    pending = list(zip(seeds, paths, strict=True))
    running: list[tuple[int, subprocess.Popen, IO[str]]] = []
    with contextlib.ExitStack() as files:
        try:
            while pending or running:
                while pending and len(running) < max(1, jobs):
                    seed, path = pending.pop(0)
                    argv = [sys.executable, "-m", "quadteam", "scenarios", "random", "--seed", str(seed),
                            "--robots", kind, "--obstacles", str(obstacles), "--out", str(path)]  # fmt: skip
                    errors = files.enter_context(tempfile.TemporaryFile("w+"))  # a file: a pipe would fill
                    process = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=errors)
                    running.append((seed, process, errors))
                for entry in [entry for entry in running if entry[1].poll() is not None]:
                    running.remove(entry)
                    seed, process, errors = entry
                    if process.returncode != 0:
                        errors.seek(0)
                        last = (errors.read().strip().splitlines() or ["no output"])[-1]
                        raise FieldError("--obstacles", f"no course drawn for seed {seed}: {last}")
                time.sleep(DRAW_POLL_S)
        finally:
            for _, process, _ in running:
                process.kill()
                process.wait()
    return [load_scenario(path) for path in paths]


def sweep_result(
    kind: str,
    controller: str,
    drawn: Sequence[tuple[int, Scenario]],
    jobs: Sequence[RunJob],
    outcomes: Sequence[RunOutcome],
    out_dir: Path,
) -> SweepResult:
    """The sweep of the ``drawn`` seeds (run as ``jobs``, in that order) from the ``outcomes`` of the runs
    that finished; a seed without an outcome is unfinished."""
    entries, unfinished = [], []
    for (seed, scenario), job, outcome in zip(drawn, jobs, outcomes_by_job(jobs, outcomes), strict=True):
        if outcome is None:
            unfinished.append(seed)
        elif outcome.ok:
            entries.append(evaluate(seed, scenario, kind, job.out_dir))
        else:
            entries.append(_failed(seed, scenario, str(outcome.error)))
    return SweepResult(kind, controller, tuple(entries), out_dir, tuple(unfinished))


def _failed(seed: int, scenario: Scenario, error: str) -> SweepEntry:
    mu = max(p.friction for p in scenario.terrain)
    return SweepEntry(
        seed, scenario.object.mass_kg, mu, len(scenario.robots), None, None, None, None, 0, 0, False, error
    )


def _f(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:+.0f} %"


def write_sweep(result: SweepResult) -> Path:
    """``sweep.json`` and ``sweep.md`` in the result's folder; returns the markdown's path."""
    out = result.out_dir
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep.json").write_text(json.dumps(result.to_json(), indent=2, allow_nan=False) + "\n")
    threshold = kind_figures(result.robots).tracking_tolerance_m
    finished = len(result.entries)
    total = finished + len(result.unfinished)
    lines = [
        f"# Sweep: {total} random scenarios, robots `{result.robots}`, controller `{result.controller}`",
        "",
    ]
    if result.interrupted:
        lines += [
            f"**Interrupted**: {finished} of {total} seeds finished; not finished "
            f"(the sweep was stopped first, counted neither as successes nor as failures): seeds "
            f"{', '.join(map(str, result.unfinished))}.",
            "",
        ]
    of = f"of {finished} finished" if result.interrupted else f"of {finished}"
    rate = "n/a" if not finished else f"{100 * result.success_rate:.0f} %"
    arrived = "n/a" if not finished else f"{100 * result.arrived_rate:.0f} %"
    if result.courses:
        lines += _course_lines(result, rate, of)
        (out / "sweep.md").write_text("\n".join(lines) + "\n")
        return out / "sweep.md"
    lines += [
        f"Success rate {rate} {of} (final error within {threshold:.2f} m, no fall); "
        f"median final error {_f(result.median_final_position_error_m)} m. Arrived {arrived} {of} (at rest "
        f"within {ARRIVED_M:.2f} m and {ARRIVED_RAD:.2f} rad of the final pose, no fall).",
        "",
        "| seed | mass (kg) | mu max | robots | final error (m) | final yaw error (rad) | RMSE (m) "
        "| mass estimate | mu m g estimate | face changes | touches changing face | contact losses | falls "
        "| arrived | success |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in result.entries:
        lines.append(
            f"| [{e.seed}](seed-{e.seed}/summary.md) | {e.mass_kg:.2f} | {e.mu:.2f} | {e.robots} "
            f"| {_f(e.final_position_error_m)} | {_f(e.final_yaw_error_rad)} | {_f(e.position_rmse_m)} "
            f"| {_pct(e.mass_estimate_error)} | {_pct(e.friction_estimate_error)} | {e.face_changes} "
            f"| {e.touches_changing_face} | {e.contact_losses} | {e.falls} | {'yes' if e.arrived else 'no'} "
            f"| {'yes' if e.success else 'no' + (f' ({e.error})' if e.error else '')} |"
        )
    lines += [f"| {seed} |{' - |' * 13} not finished |" for seed in result.unfinished]
    (out / "sweep.md").write_text("\n".join(lines) + "\n")
    return out / "sweep.md"


def _course_lines(result: SweepResult, rate: str, of: str) -> list[str]:
    """The table of a sweep of courses: success is the goal reached (``GoalRecord.reached``), no fall."""
    lines = [
        f"Success rate {rate} {of} (the goal within tolerance by its time limit, at rest, the object never "
        f"touching an obstacle, no fall); median completion time over planned time "
        f"{_f(result.median_completion_ratio, 2)} (the courses reached).",
        "",
        "| seed | mass (kg) | mu max | robots | planned (s) | completion (s) | completion / planned "
        "| path / straight | replans | obstacle touches (object, robots) | from the goal (m, rad) "
        "| face changes | falls | success |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in result.entries:
        g = e.goal
        if g is None:  # the run failed before it measured anything
            lines.append(f"| {e.seed} |{' - |' * 12} no ({e.error}) |")
            continue
        lines.append(
            f"| [{e.seed}](seed-{e.seed}/summary.md) | {e.mass_kg:.2f} | {e.mu:.2f} | {e.robots} "
            f"| {_f(g.planned_s, 1)} | {_f(g.completion_s, 1)} | {_f(g.completion_ratio, 2)} "
            f"| {_f(g.path_ratio, 2)} | {g.replans} | {g.object_touches}, {g.robot_touches} "
            f"| {_f(g.distance_m)}, {_f(g.distance_rad)} | {e.face_changes} | {e.falls} "
            f"| {'yes' if e.success else 'no' + (f' ({e.error})' if e.error else '')} |"
        )
    lines += [f"| {seed} |{' - |' * 12} not finished |" for seed in result.unfinished]
    return lines
