"""``quadteam runs`` lists run folders newest first with their headline figures; ``runs/latest`` follows."""

from __future__ import annotations

import json
import os
from pathlib import Path

from quadteam.cli import main
from quadteam.report.runs import list_runs, point_latest


def _run(root: Path, name: str, modified_s: float, **metrics: object) -> Path:
    folder = root / name
    folder.mkdir(parents=True)
    report = folder / "metrics.json"
    report.write_text(json.dumps({"scenario": name, "robots": [{"id": "r1"}], "variant": {"robots": "pusher"},
                                  "sim_time_s": 8.0, **metrics}))  # fmt: skip
    os.utime(report, (modified_s, modified_s))
    return folder


def test_runs_are_listed_newest_first_with_their_figures_and_what_has_no_report(tmp_path, capsys) -> None:
    _run(tmp_path, "old", 1_000.0, final_position_error_m=0.5, position_rmse_m=0.2, real_time_factor=0.3)
    _run(tmp_path, "new", 2_000.0, final_position_error_m=0.01234, position_rmse_m=None, real_time_factor=1.5)
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "metrics.json").write_text("{not json")
    os.utime(tmp_path / "broken" / "metrics.json", (500.0, 500.0))
    entries = list_runs(tmp_path)
    assert [e.path.name for e in entries] == ["new", "old", "broken"]
    assert entries[0].summary == "new, 1 x pusher, 8.0 s: final error 0.012 m, RMSE n/a m, RTF 1.50"
    assert entries[2].summary.startswith("unreadable report (JSONDecodeError")
    assert main(["runs", "--dir", str(tmp_path)]) == 0
    assert capsys.readouterr().out.splitlines()[0].endswith("final error 0.012 m, RMSE n/a m, RTF 1.50")
    assert main(["runs", "--dir", str(tmp_path / "none")]) == 0
    assert "no runs in" in capsys.readouterr().out


def test_latest_points_at_the_newest_run_and_is_not_listed_itself(tmp_path: Path) -> None:
    first, second = _run(tmp_path, "a", 1.0), _run(tmp_path, "b", 2.0)
    point_latest(first)
    point_latest(second)
    latest = tmp_path / "latest"
    assert latest.is_symlink() and os.readlink(latest) == "b" and latest.resolve() == second.resolve()
    assert [e.path.name for e in list_runs(tmp_path)] == ["b", "a"]


def test_a_finished_comparison_is_listed_with_its_variants(tmp_path: Path) -> None:
    folder = tmp_path / "push_line-compare"
    (folder / "controller-pd").mkdir(parents=True)
    (folder / "comparison.json").write_text(json.dumps({"controller-adaptive": {}, "controller-pd": {}}))
    (entry,) = list_runs(tmp_path)
    assert entry.summary == "comparison of 2 variants: controller-adaptive, controller-pd"


def test_an_agent_for_a_robot_without_a_face_names_none_so_the_coordinator_places_it() -> None:
    from protocol.scenario import RobotSpec
    from protocol.schema import UNPLACED
    from quadteam.team.run import RunOptions, agent_process

    endpoint = "tcp/127.0.0.1:7447"
    free = agent_process(
        RobotSpec("r1", UNPLACED, 0.0, (-1.0, 0.0, 0.0), 0.0), RunOptions(robots="pusher"), endpoint
    )
    assert not [a for a in free.args if a.startswith(("--face", "--offset"))]
    placed = agent_process(
        RobotSpec("r1", "-y", 0.1, (0.0, -1.0, 1.57), 0.0), RunOptions(robots="pusher"), endpoint
    )
    assert "--face=-y" in placed.args and "--offset=0.1" in placed.args
