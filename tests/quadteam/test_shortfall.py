"""A run with no robot at its end, or none of its scenario's initial robots, is a failure naming who never
joined and why."""

from __future__ import annotations

from quadteam.report.metrics import RobotRecord
from quadteam.report.shortfall import team_shortfall

from helpers.worlds import scenario

TWO = scenario(robot=[
    {"id": "r1", "face": "-x", "offset": -0.2, "start": [-1.2, -0.2, 0.0], "join_at": 0.0},
    {"id": "r2", "face": "-x", "offset": 0.2, "start": [-1.2, 0.2, 0.0], "join_at": 0.0},
    {"id": "r3", "face": "-x", "offset": 0.0, "start": [-1.2, 1.5, 0.0], "join_at": 2.0},
])  # fmt: skip
VANISHED = "not waited for: its agent's liveliness token vanished before it was spawned"
DROPPED = {"kind": "robot_dropped", "subject": "r2", "t": 0.0, "detail": VANISHED}


def test_a_run_with_one_initial_robot_at_its_end_had_its_team() -> None:
    assert team_shortfall(TWO, [RobotRecord("r1", "pusher", 0.0, None)], [DROPPED]) is None


def test_a_run_no_robot_joined_names_each_and_why_the_launchers_reason_first() -> None:
    line = team_shortfall(TWO, [], [DROPPED], why={"r1": "its agent was killed by SIGKILL"})
    assert line == (
        "no robot joined the run: r1 (its agent was killed by SIGKILL); "
        "r2 (not waited for: its agent's liveliness token vanished before it was spawned); "
        "r3 (its agent never asked to be spawned)"
    )


def test_a_run_whose_only_robots_joined_late_lacks_its_initial_robots() -> None:
    line = team_shortfall(TWO, [RobotRecord("r3", "pusher", 2.0, None)])
    assert line is not None and line.startswith("none of the scenario's initial robots (r1, r2) joined: r1 (")


def test_a_run_every_robot_of_which_left_before_its_end_failed() -> None:
    robots = [RobotRecord("r1", "pusher", 0.0, 3.0), RobotRecord("r2", "pusher", 0.0, 4.0)]
    line = team_shortfall(TWO, robots)
    assert line is not None and line.startswith("no robot was left at the end of the run (r1, r2 left)")
    assert "never joined: r3" in line

