"""Runs side by side (quadteam.team.batch): each job is the `quadteam run` its options say, at most `parallel`
run at once, outcomes come back in the jobs' order, failures name their error, an interrupt stops them all
and hands back the runs that had finished."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

from protocol.errors import FieldError
from quadteam.cli import build_parser
from quadteam.team.batch import BatchInterrupted, RunJob, RunOutcome, last_error, run_batch
from quadteam.team.run import RunOptions
from simulator.lockstep import Lockstep


def _options(out: Path, **changes: object) -> RunOptions:
    return dataclasses.replace(RunOptions(out_dir=out, progress=False), **changes)


def test_a_job_is_the_quadteam_run_its_options_say(tmp_path: Path) -> None:
    options = _options(tmp_path / "r", robots="pusher", controller="pd", allocator="heuristic",
                       lockstep=Lockstep.PIPELINED, deadline_s=3.5, namespace="team_b",
                       log_level="warning", face_changes=False, steering=False)  # fmt: skip
    argv = RunJob("push_line", options, seed=7, duration_s=12.5).argv()
    assert argv[:4] == [sys.executable, "-m", "quadteam", "run"]
    args = build_parser().parse_args(argv[3:])
    assert (args.scenario, args.out, args.seed, args.duration) == ("push_line", tmp_path / "r", 7, 12.5)
    assert (args.robots, args.controller, args.allocator, args.lockstep) == (
        "pusher", "pd", "heuristic", Lockstep.PIPELINED,
    )  # fmt: skip
    assert (args.deadline, args.namespace, args.log_level) == (3.5, "team_b", "warning")
    assert (args.face_changes, args.steering) == ("off", "off")
    assert args.no_progress
    default = build_parser().parse_args(RunJob("push_line", _options(tmp_path / "d")).argv()[3:])
    assert (default.face_changes, default.steering) == ("on", "on")
    assert not build_parser().parse_args(RunJob("push_line", options).argv(progress=True)[3:]).no_progress
    own_kind = RunJob("push_line", dataclasses.replace(options, robots=None)).argv()
    assert build_parser().parse_args(own_kind[3:]).robots is None  # the scenario's own kind


def test_a_job_that_a_plain_lockstep_run_cannot_be_is_refused(tmp_path: Path) -> None:
    with pytest.raises(FieldError, match="out_dir"):
        RunJob("push_line", RunOptions())
    with pytest.raises(FieldError, match="realtime"):
        RunJob("push_line", _options(tmp_path, realtime=True))
    with pytest.raises(FieldError, match="view"):
        RunJob("push_line", _options(tmp_path, view_port=8765))


def test_a_batch_refuses_no_slots_and_a_shared_folder(tmp_path: Path) -> None:
    job = RunJob("push_line", _options(tmp_path / "a"))
    with pytest.raises(FieldError, match="--jobs"):
        run_batch([job], 0)
    with pytest.raises(FieldError, match="share an output folder"):
        run_batch([job, dataclasses.replace(job, seed=2)], 2)


def test_the_last_error_line_is_the_reason_a_run_gives(tmp_path: Path) -> None:
    log = tmp_path / "launcher.log"
    log.write_text("12:00:00 quadteam INFO started\n12:00:01 quadteam ERROR run failed: simulator exited 1\n"
                   "Traceback...\n12:00:02 quadteam ERROR the second and last\n\n")  # fmt: skip
    assert last_error(log) == "the second and last"
    log.write_text("nothing but this\n")
    assert last_error(log) == "nothing but this"
    assert last_error(tmp_path / "none.log").startswith("no log")


# stand-in runs: a child that notes when it starts and stops in its folder, then sleeps or fails
_FAKE = """
import os, pathlib, signal, sys, time
out = pathlib.Path(sys.argv[1]); mode = sys.argv[2]
def stop(*_):
    (out / "stopping").write_text("term")
    time.sleep(1.0 if mode == "slow stop" else 0.0)
    (out / "stopped").write_text("term"); sys.exit(143)
signal.signal(signal.SIGTERM, stop)
(out / "pid").write_text(str(os.getpid()))
(out / "started").write_text(repr(time.monotonic()))
time.sleep(float(sys.argv[3]))
(out / "ended").write_text(repr(time.monotonic()))
if mode == "fail":
    print("12:00:00 quadteam ERROR run failed: " + out.name + " broke"); sys.exit(1)
"""


@pytest.fixture
def fake_runs(monkeypatch: pytest.MonkeyPatch):
    """RunJob.argv replaced by the stand-in; a job's seed picks it: 1 sleeps 0.6 s, 2 fails, 3 sleeps 60 s,
    4 sleeps 60 s and takes 1 s to stop."""

    def argv(self: RunJob, progress: bool = False) -> list[str]:
        modes = {1: ("ok", 0.6), 2: ("fail", 0.3), 3: ("ok", 60.0), 4: ("slow stop", 60.0)}
        mode, sleep_s = modes[self.seed or 1]
        return [sys.executable, "-c", _FAKE, str(self.out_dir), mode, str(sleep_s)]

    monkeypatch.setattr(RunJob, "argv", argv)


@pytest.fixture
def ctrl_c():
    """SIGINT raises KeyboardInterrupt here, as it does at a terminal: a shell that starts the tests in the
    background has them ignore it."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def _interrupt_once(*files: Path) -> threading.Event:
    """Send this process SIGINT, as Ctrl-C would, once every one of ``files`` exists: the batch has got that
    far, however loaded the machine. Set the returned event to call it off."""
    done = threading.Event()

    def watch() -> None:
        while not done.wait(0.02):
            if all(f.exists() for f in files):
                os.kill(os.getpid(), signal.SIGINT)
                return

    threading.Thread(target=watch, daemon=True).start()
    return done


def _span(out: Path) -> tuple[float, float]:
    return float((out / "started").read_text()), float((out / "ended").read_text())


@pytest.mark.system
def test_at_most_parallel_runs_at_once_and_outcomes_in_job_order(tmp_path: Path, fake_runs: None) -> None:
    jobs = [RunJob("s", _options(tmp_path / f"job{i}"), seed=2 if i == 1 else 1) for i in range(5)]
    seen: list[tuple[int, bool]] = []
    outcomes = run_batch(jobs, 2, lambda n, o: seen.append((n, o.ok)))
    assert [o.job for o in outcomes] == jobs
    assert [o.ok for o in outcomes] == [True, False, True, True, True]
    assert outcomes[1].returncode == 1 and outcomes[1].error == "run failed: job1 broke"
    assert [n for n, _ in seen] == [1, 2, 3, 4, 5]
    spans = [_span(j.out_dir) for j in jobs]
    alive_at_starts = [sum(s <= t < e for s, e in spans) for t, _ in spans]
    assert max(alive_at_starts) == 2  # never more than two at once, and both slots used


@pytest.mark.system
def test_one_at_a_time_runs_one_after_the_other(tmp_path: Path, fake_runs: None) -> None:
    jobs = [RunJob("s", _options(tmp_path / f"job{i}")) for i in range(3)]
    assert all(o.ok for o in run_batch(jobs, 1))
    spans = [_span(j.out_dir) for j in jobs]
    assert all(spans[i][1] <= spans[i + 1][0] for i in range(2))


@pytest.mark.system
def test_an_interrupted_batch_stops_every_running_run_and_starts_no_more(
    tmp_path: Path, fake_runs: None, ctrl_c: None
) -> None:
    jobs = [RunJob("s", _options(tmp_path / f"job{i}"), seed=3) for i in range(3)]
    watch = _interrupt_once(jobs[0].out_dir / "started", jobs[1].out_dir / "started")
    started = time.monotonic()
    try:
        with pytest.raises(KeyboardInterrupt):
            run_batch(jobs, 2)
    finally:
        watch.set()
    assert time.monotonic() - started < 30  # the runs sleep 60 s: they were stopped
    assert [(j.out_dir / "stopped").is_file() for j in jobs] == [True, True, False]
    assert not (jobs[2].out_dir / "started").exists()


@pytest.mark.system
def test_a_second_ctrl_c_while_the_batch_stops_its_runs_still_stops_every_one(
    tmp_path: Path, fake_runs: None, ctrl_c: None
) -> None:
    jobs = [RunJob("s", _options(tmp_path / f"job{i}"), seed=4) for i in range(2)]
    first = _interrupt_once(jobs[0].out_dir / "started", jobs[1].out_dir / "started")
    second = _interrupt_once(jobs[0].out_dir / "stopping")  # while the batch waits for the first to stop
    try:
        with pytest.raises(KeyboardInterrupt):
            run_batch(jobs, 2)
    finally:
        first.set()
        second.set()
        left = [j for j in jobs if not (j.out_dir / "stopped").is_file()]
        for job in left:  # had the batch left it running, it goes now: the test leaves no process behind
            with contextlib.suppress(ProcessLookupError):
                os.kill(int((job.out_dir / "pid").read_text()), signal.SIGKILL)
    assert left == []


def test_outcome_ok_is_a_zero_exit(tmp_path: Path) -> None:
    job = RunJob("s", _options(tmp_path))
    assert RunOutcome(job, 0, None).ok and not RunOutcome(job, 130, "interrupted").ok


@pytest.mark.system
def test_an_interrupted_batch_hands_back_the_runs_that_finished_and_not_the_ones_it_stopped(
    tmp_path: Path, fake_runs: None, ctrl_c: None
) -> None:
    jobs = [RunJob("s", _options(tmp_path / f"job{i}"), seed=seed) for i, seed in enumerate((1, 3, 2, 3))]
    # job3 starts once job0 and job2 have ended, and job1 runs on
    watch = _interrupt_once(jobs[1].out_dir / "started", jobs[3].out_dir / "started")
    try:
        with pytest.raises(BatchInterrupted) as stopped:
            run_batch(jobs, 2)
    finally:
        watch.set()
    # job0 ran and job2 failed on their own; job1 and job3 were stopped mid-way
    assert [(o.job, o.ok) for o in stopped.value.outcomes] == [(jobs[0], True), (jobs[2], False)]
    assert [(j.out_dir / "stopped").is_file() for j in jobs] == [False, True, False, True]
