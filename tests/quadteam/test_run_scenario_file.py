"""``quadteam run`` starts its children on the run folder's scenario.toml: the scenario that runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from protocol.scenario import load_scenario
from quadteam.report.summary import save_scenario
from quadteam.team.run import RunOptions, team_processes
from scenarios import builtin_path


def test_the_run_folder_keeps_the_scenario_that_runs_with_its_overrides(tmp_path: Path) -> None:
    ran = load_scenario(builtin_path("push_line")).with_overrides(seed=7, duration_s=3.0)
    path = save_scenario(tmp_path, ran, "push_line")
    assert path == tmp_path / "scenario.toml"
    assert load_scenario(path) == ran
    assert path.read_text().startswith("# push_line, as this run used it\n")


def test_the_children_read_the_run_folders_file_and_are_not_given_the_overrides_again(tmp_path: Path) -> None:
    ran = load_scenario(builtin_path("push_line")).with_overrides(seed=7, duration_s=3.0)
    path = str(save_scenario(tmp_path, ran, "push_line"))
    options = RunOptions(robots="pusher", view_port=8765)
    specs = {spec.name: spec for spec in team_processes(ran, path, options, "tcp/127.0.0.1:7447")}
    for name in ("simulator", "coordinator", "view"):
        assert specs[name].args[0] == path, name
        assert not any(arg.startswith(("--seed", "--duration")) for arg in specs[name].args), name


@pytest.mark.system
def test_three_pushers_runs_as_its_file_says_cut_by_duration_and_ends_with_a_short_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from quadteam.cli import main

    out = tmp_path / "run"
    assert main(["run", "three_pushers", "--duration", "3", "--no-progress", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("three_pushers: 3 robots, 3.0 s simulated")
    assert "cut by --duration: load of 2 kg dropped at 5 s: not dropped" in lines
    assert lines[-1].startswith(f"report: {out / 'summary.md'}") and len(lines) <= 6
    ran = load_scenario(out / "scenario.toml")
    assert ran.duration_s == 3.0 and ran.events == ()
    header = (out / "scenario.toml").read_text().splitlines()[:2]
    assert header == ["# three_pushers, as this run used it",
                      "# cut by --duration: load of 2 kg dropped at 5 s: not dropped"]  # fmt: skip
    robots = json.loads((out / "metrics.json").read_text())["robots"]
    assert [r["kind"] for r in robots] == ["pusher"] * 3  # the kind the file names, no --robot given


@pytest.mark.system
def test_a_robot_started_against_an_obstacle_is_counted_and_the_object_beside_one_is_not(
    tmp_path: Path,
) -> None:
    from dataclasses import replace

    from protocol.obstacles import Obstacle, ObstacleShape
    from protocol.scenario import scenario_toml
    from quadteam.cli import main

    # push_line's r1 starts at (-1.3, -0.35) facing +x, its side 0.09 m from its centre: a pillar's edge 2 cm
    # into it; another pillar stands 5 cm beside the box's -y face, which the path turns away from
    course = (Obstacle(ObstacleShape.CYLINDER, (-1.3, -0.52), radius_m=0.1),
              Obstacle(ObstacleShape.CYLINDER, (0.0, -0.45), radius_m=0.1))  # fmt: skip
    path = tmp_path / "course.toml"
    path.write_text(scenario_toml(replace(load_scenario(builtin_path("push_line")), obstacles=course)))
    out = tmp_path / "run"
    argv = ["run", str(path), "--robot", "pusher", "--duration", "4", "--no-progress", "--out", str(out)]
    assert main(argv) == 0
    touches = json.loads((out / "metrics.json").read_text())["obstacle_touches"]
    assert [(t["who"], t["obstacle"]) for t in touches] == [("r1", 0)]
    assert "| obstacle touches (object, robots) | 0, 1 |" in (out / "summary.md").read_text()
