"""Reports: phases from synthetic series, ``--vary`` parsing, an interrupted comparison's summary, and one
short team run reported end to end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from protocol.messages import ObjectState, WorldEvent
from protocol.scenario import load_scenario
from quadteam.cli import main
from quadteam.recording.runlog import RunLog
from quadteam.report.compare import Variation, comparison_jobs, interrupted_comparison, variants
from quadteam.report.metrics import TrackingSeries
from quadteam.report.phases import join_phases, terrain_phases
from quadteam.report.summary import PLOTS, write_report
from quadteam.team.batch import RunOutcome
from quadteam.team.run import Progress, RunInterrupted, RunOptions, run_scenario
from scenarios import builtin_path

from helpers.worlds import ticks, write_log, write_scenario


def strict_json_loads(text: str) -> dict:
    """``json.loads`` that refuses NaN and Infinity, as every JSON reader but Python's does."""

    def refuse(constant: str) -> None:
        raise ValueError(f"not strict JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


def _series(error_before: float, error_after: float, t_switch: float) -> TrackingSeries:
    """p moves along x at 0.1 m/s with a constant lateral error that changes at ``t_switch``."""
    t = np.arange(0.0, 20.0, 0.01)
    q_d = np.stack([0.1 * t, np.zeros_like(t), np.zeros_like(t)], axis=1)
    q = q_d + np.stack([np.zeros_like(t), np.where(t < t_switch, error_before, error_after), 0 * t], axis=1)
    return TrackingSeries(t, q, q_d)


def test_join_phases_split_at_the_join_and_compare_5_s_windows() -> None:
    series = _series(0.2, 0.05, 10.0)
    run = RunLog(events=[WorldEvent(step=5000, sim_time_s=10.0, kind="robot_joined", subject="r3",
                                    detail="pusher spawned")])  # fmt: skip
    phases = {p.name: p for p in join_phases(series, run)}
    assert phases["before r3 joins"].mean_position_error_m == pytest.approx(0.2)
    assert phases["after r3 joins"].mean_position_error_m == pytest.approx(0.05)
    window = phases["5 s before r3 joins"]
    assert (window.start_s, window.end_s) == (5.0, 10.0)
    assert phases["last 5 s (r3 in)"].position_rmse_m == pytest.approx(0.05)


def test_terrain_phases_follow_the_patch_under_the_object_centre() -> None:
    # grass past x = 1.2; p is 0.4 m behind the centre
    scenario = load_scenario(builtin_path("terrain_transition"))
    series = _series(0.0, 0.0, 0.0)
    phases = terrain_phases(scenario, series, RunLog())
    assert [p.name for p in phases] == ["object mu 0.3", "object mu 0.8"]
    # the centre crosses x = 1.2 when p is at x = 0.8, at t = 8 s
    assert phases[1].start_s == pytest.approx(8.0, abs=0.011)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("controller", "expected NAME=V1,V2"),
        ("colour=red,blue", "unknown option 'colour'"),
        ("seed=1,x", "'x' is not a valid value"),
        ("controller=pd,pd", "repeated value"),
    ],
)
def test_bad_vary_flags_name_what_is_wrong(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Variation.parse(text)


def test_variants_are_every_combination() -> None:
    found = variants([Variation.parse("controller=adaptive,pd"), Variation.parse("seed=0,1")])
    names = [v.name for v in found]
    assert names == [f"controller-{c}_seed-{s}" for c in ("adaptive", "pd") for s in (0, 1)]


def test_an_interrupted_comparison_names_what_did_not_finish_and_leaves_it_out(tmp_path: Path) -> None:
    scenario = load_scenario(builtin_path("push_line"))
    variation = Variation("controller", ("adaptive", "pd"))
    prepared = comparison_jobs(scenario, "push_line", RunOptions(), [variation], tmp_path)
    # adaptive failed on its own; pd was stopped mid-way (or never started)
    stopped = interrupted_comparison(scenario, prepared, [RunOutcome(prepared[0].job, 1, "broke")], tmp_path)
    assert isinstance(stopped, RunInterrupted)
    assert str(stopped) == (
        f"1 of 2 variants finished (not finished: controller-pd); partial comparison: {tmp_path}/summary.md"
    )
    summary = (tmp_path / "summary.md").read_text().splitlines()
    assert summary[2] == ("**Interrupted**: 1 of 2 variants finished; not finished: `controller-pd`. "
                          "Finished but failed: `controller-adaptive` (broke).")  # fmt: skip
    assert json.loads((tmp_path / "comparison.json").read_text()) == {}


@pytest.mark.system
def test_a_run_writes_its_report_and_quadteam_report_regenerates_it(tmp_path: Path, capsys) -> None:
    source = write_scenario(tmp_path / "join.toml", duration=3.0, late_join_at=1.5)
    scenario = load_scenario(source).with_overrides(duration_s=2.5, seed=4)  # as --duration 2.5 --seed 4
    out = tmp_path / "run"
    metrics, _ = run_scenario(scenario, str(source), RunOptions(robots="pusher", out_dir=out, progress=False))
    for name in ("metrics.json", "summary.md", "scenario.toml", *PLOTS):
        assert (out / name).is_file(), name
    assert load_scenario(out / "scenario.toml") == scenario  # the scenario that ran, not the file's
    written = strict_json_loads((out / "metrics.json").read_text())
    assert written["departed_processes"] == [] and written["sim_time_s"] == pytest.approx(2.5)
    assert written["variant"] == {"controller": "adaptive", "allocator": "qp", "robots": "pusher"}
    phases = {p["name"]: p for p in written["phases"]}
    assert phases["before r2 joins"]["end_s"] == pytest.approx(1.5, abs=0.01)
    assert "| position RMSE (m) | " + f"{metrics.position_rmse_m:.3f} |" in (out / "summary.md").read_text()
    (out / "metrics.json").unlink()
    assert main(["report", str(out / "run.mcap")]) == 0
    departed = [{"name": "agent-r2", "exit_code": -9}]
    (out / "metrics.json").write_text(json.dumps({**written, "departed_processes": departed}))
    assert main(["report", str(out / "run.mcap")]) == 0
    again = strict_json_loads((out / "metrics.json").read_text())
    assert again["departed_processes"] == departed  # only the launcher knew it
    assert set(again) == set(written)
    assert again["phases"] == written["phases"]
    assert again["position_rmse_m"] == written["position_rmse_m"]
    for name in PLOTS:
        (out / name).unlink()
    write_report(out, plots=False)  # as the benchmark's runs: metrics and summary, no plots
    assert not any((out / name).exists() for name in PLOTS) and "![" not in (out / "summary.md").read_text()
    assert main(["report", str(out)]) == 0 and all((out / name).is_file() for name in PLOTS)
    assert "video.mp4" not in (out / "summary.md").read_text()  # no video, no link
    (out / "video.mp4").write_bytes(b"")  # as `--video` leaves it
    assert main(["report", str(out)]) == 0
    assert "[video.mp4](video.mp4)" in (out / "summary.md").read_text()
    assert main(["report", str(tmp_path / "nowhere")]) == 2
    assert "nowhere: no such file" in capsys.readouterr().err


def test_metrics_json_is_strict_json_with_null_for_what_a_run_could_not_measure(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    folder.mkdir()
    write_scenario(folder / "scenario.toml", duration=1.0)
    write_log(folder / "run.mcap", ticks(50))  # ticks, but no object state: no tracking error to compute
    assert main(["report", str(folder)]) == 0
    text = (folder / "metrics.json").read_text()
    metrics = strict_json_loads(text)
    assert metrics["position_rmse_m"] is None and metrics["command_latency_median_ms"] is None
    assert all(p["position_rmse_m"] is None for p in metrics["phases"])


def test_the_progress_line_says_what_it_waits_for_and_prints_the_end_once(capsys) -> None:
    progress = Progress(load_scenario(builtin_path("push_line")), enabled=True)
    progress.show()
    assert "waiting for the simulator to start" in capsys.readouterr().err
    state = ObjectState(step=500, sim_time_s=1.0, pose=(0.1, 0.0, 0.0), velocity=(0.0, 0.0, 0.0))
    progress.on_message("quadteam/object/state", state)
    progress._last = 0.0  # past the period between lines
    progress.show()
    progress.show(final=True)
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and "1.00/22.0 s" in lines[0] and "nan" not in lines[0]


def test_the_progress_line_does_not_say_waiting_twice_off_a_terminal(capsys) -> None:
    progress = Progress(load_scenario(builtin_path("push_line")), enabled=True)
    progress.show()
    progress._last = 0.0
    progress.show()
    progress.show(final=True)
    assert capsys.readouterr().err.count("waiting for the simulator") == 1


def test_the_progress_line_on_a_terminal_covers_the_tail_of_a_longer_line(capsys) -> None:
    progress = Progress(load_scenario(builtin_path("push_line")), enabled=True)
    progress.tty = True
    progress.show()  # the long "waiting" line
    state = ObjectState(step=500, sim_time_s=1.0, pose=(0.1, 0.0, 0.0), velocity=(0.0, 0.0, 0.0))
    progress.on_message("quadteam/object/state", state)
    progress._last = 0.0
    progress.show()
    waiting, running = capsys.readouterr().err.split("\r")[1:]
    assert "waiting" in waiting and "1.00/22.0 s" in running
    assert len(running) >= len(waiting) and running.rstrip(" ") != running


def test_the_phase_table_has_one_row_for_a_join_window_that_spans_its_whole_side() -> None:
    from quadteam.report.summary import phases_table

    series = _series(0.2, 0.05, 5.0)
    run = RunLog(events=[WorldEvent(step=2500, sim_time_s=5.0, kind="robot_joined", subject="r3",
                                    detail="pusher spawned")])  # fmt: skip
    rows = phases_table(tuple(join_phases(series, run)))[2:]
    spans = [row.split("|")[2:4] for row in rows]
    assert len(spans) == len(set(map(tuple, spans))) == 3  # before = the 5 s before; after; the last 5 s
    assert rows[0].startswith("| before r3 joins |")


def test_a_run_ends_with_its_headline_figures_what_was_cut_and_where_the_report_is(tmp_path: Path) -> None:
    from quadteam.report.metrics import RunMetrics
    from quadteam.report.summary import end_of_run

    metrics = RunMetrics("push_line", 0, 8.0, 16.0, 0.5, 0.0321, 0.01, 0.0456, 0.02, 0.09, 1, 0, 0, 0)
    text = end_of_run(metrics, tmp_path, ["robot r3 joins at 12 s: not run"])
    lines = text.splitlines()
    assert len(lines) == 5
    assert "final 0.046 m, RMSE 0.032 m, max 0.090 m" in lines[1]
    assert "1 contact losses, 0 falls" in lines[2]
    assert lines[3] == "cut by --duration: robot r3 joins at 12 s: not run"
    assert lines[4].startswith(f"report: {tmp_path / 'summary.md'}")
