"""Several lockstep runs side by side: each one a ``quadteam run`` process, at most ``jobs`` at a time.

A lockstep run's result does not depend on the machine's speed or on what else it runs (bit-identical on
rerun), so the runs of a sweep, a comparison or the reproduction can share the machine. One team leaves
cycles idle while a tick's chain (states out, decisions, commands in) waits on its slowest link; a second
team uses them (docs/performance.md, "Batches"). Each run is a child process with its own team, so an
interrupted batch stops its teams as an interrupted ``quadteam run`` does, and one run's failure is its own.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from protocol.errors import FieldError
from protocol.process import number, stop_signals_held
from quadteam.team.run import RunOptions

LOG_NAME = "launcher.log"
"""each run's own output (its log lines and end-of-run figures), in ``DIR/logs/``"""
POLL_S = 0.2
"""how often the batch looks for a finished run"""
STOP_WAIT_S = 60.0
"""how long an interrupted run may take to stop its team before it is killed"""


def default_jobs() -> int:
    """Runs at once when none is asked for: two where there are two cores or more (docs/performance.md)."""
    return 2 if (os.cpu_count() or 1) >= 2 else 1


def add_jobs_arg(parser: argparse.ArgumentParser) -> None:
    """``--jobs N``: how many runs at once (the sweep, the comparison and the reproduction take it)."""
    parser.add_argument(
        "--jobs", type=number(int, 1), default=default_jobs(), metavar="N",
        help="runs at once; a lockstep run's result does not depend on it (default: %(default)s, "
        "two on a machine with two cores or more)",
    )  # fmt: skip


@dataclass(frozen=True, slots=True)
class RunJob:
    """One run of a batch: ``quadteam run SOURCE`` with ``options`` (their ``out_dir`` is where it goes)."""

    source: str
    """a scenario file, or the name of a built-in scenario"""
    options: RunOptions
    seed: int | None = None
    """overrides the scenario's seed (``--seed``)"""
    duration_s: float | None = None
    """overrides the scenario's duration (``--duration``), s"""

    def __post_init__(self) -> None:
        o = self.options
        if o.out_dir is None:
            raise FieldError("out_dir", "a batch run needs its own output folder")
        if o.realtime:
            raise FieldError("realtime", "a batch runs lockstep only: real-time teams would slow each other")
        if not o.coordinator or o.view_port is not None or o.video or not o.plots:
            raise FieldError("options", "a batch run is a plain `quadteam run` (coordinator, no view, video)")

    @property
    def out_dir(self) -> Path:
        assert self.options.out_dir is not None  # checked at construction
        return self.options.out_dir

    def argv(self, progress: bool = False) -> list[str]:
        """The command line of this run (``progress``: with its progress line)."""
        o = self.options
        argv = [sys.executable, "-m", "quadteam", "run", self.source, f"--out={self.out_dir}",
                f"--controller={o.controller}", f"--allocator={o.allocator}",
                f"--face-changes={'on' if o.face_changes else 'off'}",
                f"--steering={'on' if o.steering else 'off'}",
                f"--lockstep={o.lockstep.value}", f"--deadline={o.deadline_s!r}",
                f"--namespace={o.namespace}", f"--log-level={o.log_level}"]  # fmt: skip
        if o.robots is not None:  # None: the scenario's own kind
            argv.append(f"--robot={o.robots}")
        if self.seed is not None:
            argv.append(f"--seed={self.seed}")
        if self.duration_s is not None:
            argv.append(f"--duration={self.duration_s!r}")
        if not progress:
            argv.append("--no-progress")
        return argv


@dataclass(frozen=True, slots=True)
class RunOutcome:
    """How one run of a batch ended."""

    job: RunJob
    returncode: int
    error: str | None
    """the run's last error line when it failed (its whole output is in ``DIR/logs/launcher.log``)"""

    @property
    def ok(self) -> bool:
        return self.returncode == 0

    @property
    def verdict(self) -> str:
        """``ran``, or ``failed: <error>``: how a progress line says it ended."""
        return "ran" if self.ok else f"failed: {self.error}"


def last_error(log: Path) -> str:
    """The message of ``log``'s last ERROR line (``HH:MM:SS name ERROR message``), or its last line."""
    try:
        lines = [line.strip() for line in log.read_text(errors="replace").splitlines() if line.strip()]
    except OSError as exc:
        return f"no log ({exc.strerror})"
    for line in reversed(lines):
        head, sep, message = line.partition(" ERROR ")
        if sep and len(head.split()) == 2:
            return message
    return lines[-1] if lines else "no output"


class _Running:
    """One started run: its process and where its output goes."""

    def __init__(self, index: int, job: RunJob, inherit_output: bool) -> None:
        self.index, self.job = index, job
        logs = job.out_dir / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        self.log = logs / LOG_NAME
        self._out = None if inherit_output else self.log.open("wb")
        # a session of its own: a Ctrl-C at the terminal reaches the batch alone, which then stops each run
        # once (a second signal would cut short the run's own stopping of its team)
        self.popen = subprocess.Popen(
            job.argv(progress=inherit_output), stdin=subprocess.DEVNULL, stdout=self._out,
            stderr=subprocess.STDOUT if self._out else None, start_new_session=True,
        )  # fmt: skip

    def outcome(self) -> RunOutcome:
        code = self.popen.wait()
        if self._out is not None:
            self._out.close()
        return RunOutcome(self.job, code, None if code == 0 else last_error(self.log))

    def stop(self) -> None:
        """Stop its team as Ctrl-C would (SIGTERM is Ctrl-C to ``quadteam run``), then kill it if it hangs."""
        if self.popen.poll() is None:
            self.popen.terminate()
            try:
                self.popen.wait(STOP_WAIT_S)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
        if self._out is not None:
            self._out.close()


def outcomes_by_job(jobs: Sequence[RunJob], outcomes: Sequence[RunOutcome]) -> list[RunOutcome | None]:
    """Each of ``jobs``' outcome among ``outcomes``, in the jobs' order; None for a run that did not finish
    (an interrupted batch's)."""
    ended = {outcome.job.out_dir: outcome for outcome in outcomes}
    return [ended.get(job.out_dir) for job in jobs]


class BatchInterrupted(KeyboardInterrupt):
    """A stop signal ended a batch: every running team was stopped and no more runs were started.

    A KeyboardInterrupt, so a caller that only needs to stop still catches it as one; a caller that reports
    what finished reads ``outcomes``.
    """

    def __init__(self, outcomes: Sequence[RunOutcome]) -> None:
        super().__init__(f"{len(outcomes)} runs finished before the batch was stopped")
        self.outcomes = tuple(outcomes)
        """the runs that ended on their own before the batch was stopped, in the jobs' order (a run the
        batch stopped is not among them: its figures are partial)"""


def run_batch(
    jobs: Sequence[RunJob],
    parallel: int,
    on_done: Callable[[int, RunOutcome], None] | None = None,
    show_progress: bool = False,
) -> list[RunOutcome]:
    """Run every job, ``parallel`` at a time, in the order given; the outcomes in that order.

    ``on_done(finished, outcome)`` is called as each run ends (``finished`` runs so far, this one included).
    ``show_progress``: with one run at a time, each run's progress line and log go to this process's stderr
    (otherwise to ``DIR/logs/launcher.log``). A KeyboardInterrupt (SIGINT, or SIGTERM with
    ``interrupt_on_stop_signal``) stops every running team, then BatchInterrupted says which runs finished.
    """
    if parallel < 1:
        raise FieldError("--jobs", f"must be >= 1, got {parallel}")
    out_dirs = [job.out_dir.resolve() for job in jobs]
    if len(set(out_dirs)) != len(out_dirs):
        raise FieldError("out_dir", "two runs of a batch share an output folder")
    inherit = show_progress and parallel == 1
    outcomes: list[RunOutcome | None] = [None] * len(jobs)
    waiting = list(enumerate(jobs))
    running: list[_Running] = []
    finished = 0
    try:
        while waiting or running:
            while waiting and len(running) < parallel:
                index, job = waiting.pop(0)
                running.append(_Running(index, job, inherit))
            done = [r for r in running if r.popen.poll() is not None]
            if not done:
                time.sleep(POLL_S)
                continue
            for r in done:
                running.remove(r)
                outcome = outcomes[r.index] = r.outcome()
                finished += 1
                if on_done is not None:
                    on_done(finished, outcome)
    except KeyboardInterrupt:
        # a run that had already ended on its own finished; the others are stopped mid-way, every one of
        # them whatever Ctrl-C comes meanwhile
        with stop_signals_held():
            for r in running:
                if r.popen.poll() is not None:
                    outcomes[r.index] = r.outcome()
                else:
                    r.stop()
        raise BatchInterrupted([o for o in outcomes if o is not None]) from None
    except BaseException:
        with stop_signals_held():
            for r in running:
                r.stop()
        raise
    return [o for o in outcomes if o is not None]
