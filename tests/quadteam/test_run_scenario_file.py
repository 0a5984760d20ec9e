"""``quadteam run`` starts its children on the run folder's scenario.toml: the scenario that runs."""

from __future__ import annotations

from pathlib import Path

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
