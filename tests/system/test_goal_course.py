"""A scenario with a goal, run for real: the coordinator plans the way through the obstacles at the start, the
team pushes the unknown box along it, and the box comes to rest at the goal without touching a wall."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from protocol.messages import PathPlan
from quadteam.recording.runlog import read_run_log

pytestmark = pytest.mark.system


def test_two_pushers_take_the_box_through_the_gap_to_the_goal_along_the_coordinators_plan(
    tmp_path: Path,
) -> None:
    from quadteam.cli import main

    out = tmp_path / "run"
    assert main(["run", "through_gap", "--no-progress", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    goal = metrics["goal"]
    assert goal["reached"], goal
    assert goal["final_position_error_m"] <= 0.05 and goal["final_yaw_error_rad"] <= 0.05
    assert goal["completion_s"] <= 1.5 * goal["planned_s"]
    assert metrics["obstacle_touches"] == [] and metrics["falls"] == 0
    plans = read_run_log(out / "run.mcap").plans
    assert [p.index for p in plans] == list(range(len(plans))) and all(isinstance(p, PathPlan) for p in plans)
    assert plans[0].times_s[0] == pytest.approx(1.0)  # the first plan, made at the start, moves 1 s in
    assert "| goal reached (within 0.05 m, 0.05 rad, by 38 s) | yes, at " in (out / "summary.md").read_text()
