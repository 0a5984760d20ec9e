"""A robot's own way to its face goes round the course's obstacles (closed loop, in-process, pushers)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from coordinator.planner import PlannerConfig
from protocol.messages import WorldInfo
from protocol.obstacles import Obstacle, ObstacleShape
from protocol.scenario import load_scenario
from scenarios import builtin_path

from helpers.closed_loop import run_closed_loop

# push_line with r1 starting 2.5 m behind the box: it would walk straight to its place behind the -x face,
# through this pillar
PILLAR = Obstacle(ObstacleShape.CYLINDER, (-1.6, -0.5), radius_m=0.15)


def _course():
    written = load_scenario(builtin_path("push_line"))
    robots = (replace(written.robots[0], start=(-2.5, -0.8, 0.0)), *written.robots[1:])
    return replace(written, robots=robots, obstacles=(PILLAR,))


def test_a_robot_walks_round_a_pillar_on_its_way_to_the_object_and_pushes() -> None:
    run = run_closed_loop(_course(), PlannerConfig(), duration_s=6.0)
    assert run.obstacle_touches == []
    assert "push" in run.modes["r1"] and run.modes["r1"][-1] == "push"


def test_a_robot_blind_to_the_pillar_walks_into_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(WorldInfo, "obstacles", lambda self: ())
    run = run_closed_loop(_course(), PlannerConfig(), duration_s=3.0)
    assert {who for _, who in run.obstacle_touches} == {"r1"}
