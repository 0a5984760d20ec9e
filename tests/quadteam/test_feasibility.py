"""Whether a team fits a scenario and can give the pushes its path needs (quadteam/team/feasibility.py)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

import scenarios
from protocol.errors import ScenarioError
from protocol.scenario import load_scenario

PUSHER_WIDTH_M, PUSHER_LENGTH_M = 0.18, 0.54


def _with_robots(scenario, offsets, face_name="-x"):
    from dataclasses import replace

    from protocol.scenario import RobotSpec

    robots = tuple(
        RobotSpec(f"r{i + 1}", face_name, o, (-1.3, o * 3, 0.0), 0.0) for i, o in enumerate(offsets)
    )
    return replace(scenario, robots=robots)


def test_a1s_too_wide_for_their_face_name_the_robots_and_the_face() -> None:
    from quadteam.team.feasibility import check_team_fits

    scenario = _with_robots(load_scenario(scenarios.builtin_path("push_line")), (-0.25, 0.0, 0.25))
    check_team_fits(scenario, 0.18)  # pushers fit
    with pytest.raises(ScenarioError, match=r"robots r1 and r2 on face -x are 0\.25 m apart.*0\.30 m"):
        check_team_fits(scenario, 0.30)


def test_too_many_robots_for_a_face_name_them_all() -> None:
    from quadteam.team.feasibility import check_team_fits

    scenario = _with_robots(load_scenario(scenarios.builtin_path("push_line")), (-0.29, -0.1, 0.1, 0.29))
    with pytest.raises(ScenarioError, match="robots r1, r2, r3 and r4 on face -x do not fit"):
        check_team_fits(scenario, 0.30)


def test_a_start_inside_the_object_is_an_error() -> None:
    from dataclasses import replace

    from quadteam.team.feasibility import check_team_fits

    scenario = load_scenario(scenarios.builtin_path("push_line"))
    inside = replace(scenario.robots[0], start=(0.0, 0.0, 0.0))
    with pytest.raises(ScenarioError, match=r"robot r1 starts 0\.00 m from the object.s footprint"):
        check_team_fits(replace(scenario, robots=(inside, scenario.robots[1])), 0.18)


def test_default_demo_asks_only_for_pushes_its_team_can_give() -> None:
    from quadteam.team.feasibility import push_direction_warnings

    assert push_direction_warnings(load_scenario(scenarios.builtin_path("push_line"))) == []


def test_straight_path_turned_by_back_robots_warns_of_the_sideways_push() -> None:
    from dataclasses import replace

    from protocol.scenario import TrajectorySpec
    from quadteam.team.feasibility import push_direction_warnings

    scenario = load_scenario(scenarios.builtin_path("push_line"))
    old = TrajectorySpec(kind="line", times_s=(1.0, 21.0), points=((0, 0, 0), (1.5, 0, 0.2)))
    (warning,) = push_direction_warnings(replace(scenario, trajectory=old))
    assert "a push toward -y in the object's frame" in warning
    assert "toward +x: r1 and r2" in warning
    assert "closest wrench it can" in warning


def test_a_robot_inside_the_object_at_its_initial_pose_is_an_error_even_where_the_path_starts_elsewhere() -> (
    None
):
    from quadteam.team.feasibility import check_team_fits

    scenario = load_scenario(scenarios.builtin_path("push_line"))  # its path starts at the origin
    r1 = scenario.robots[0]
    moved = replace(scenario, object=replace(scenario.object, initial_pose=(r1.start[0], r1.start[1], 0.0)))
    with pytest.raises(ScenarioError, match=r"robot\[0\]\.start: robot r1 starts 0\.00 m from the object"):
        check_team_fits(moved, PUSHER_WIDTH_M)


def test_a_robot_whose_body_reaches_into_the_object_is_an_error_with_its_kinds_length() -> None:
    from quadteam.team.feasibility import check_team_fits

    scenario = load_scenario(scenarios.builtin_path("push_line"))
    face_x = scenario.object.footprint_about_p()[0]
    close = replace(scenario.robots[0], start=(face_x - 0.2, -0.35, 0.0))  # 0.2 m: clear of a 0.18 m disc
    team = replace(scenario, robots=(close, scenario.robots[1]))
    check_team_fits(team, PUSHER_WIDTH_M)  # as a disc of its width it is clear
    with pytest.raises(
        ScenarioError, match=r"robot\[0\]\.start: robot r1 \(0\.54 x 0\.18 m\).*overlaps the obj"
    ):
        check_team_fits(team, PUSHER_WIDTH_M, PUSHER_LENGTH_M)


def test_two_robots_whose_bodies_overlap_at_their_starts_are_an_error_naming_the_second() -> None:
    from quadteam.team.feasibility import check_team_fits

    scenario = load_scenario(scenarios.builtin_path("push_line"))
    r1, r2 = scenario.robots
    across = replace(r2, start=(r1.start[0], r1.start[1] + 0.2, math.pi / 2))  # 0.2 m apart, turned across
    team = replace(scenario, robots=(r1, across))
    check_team_fits(team, PUSHER_WIDTH_M)
    with pytest.raises(
        ScenarioError, match=r"robot\[1\]\.start: robots r1 and r2 \(0\.54 x 0\.18 m each\) overlap"
    ):
        check_team_fits(team, PUSHER_WIDTH_M, PUSHER_LENGTH_M)


def test_every_built_in_scenario_passes_the_checks_for_the_kinds_it_is_run_with() -> None:
    from protocol.robot_kind import Kind
    from quadteam.team.feasibility import check_team_fits
    from robot_agent.kinds import kind_figures

    for path in sorted(Path(scenarios.__file__).parent.rglob("*.toml")):
        scenario = load_scenario(path)
        kinds = [Kind.PUSHER] if path.stem == "three_pushers" else list(Kind)  # three abreast: pushers only
        for kind in kinds:
            check_team_fits(scenario, kind_figures(kind).width_m, kind_figures(kind).length_m)


def test_robots_without_faces_are_checked_where_the_coordinator_will_place_them() -> None:
    from protocol.geometry import face
    from protocol.scenario import RobotSpec, TrajectorySpec
    from protocol.schema import UNPLACED
    from quadteam.team.feasibility import placed_team

    # push_line's box moved sideways, toward +y, by two robots that start beside its -y face, ends apart
    scenario = load_scenario(scenarios.builtin_path("push_line"))
    sideways = TrajectorySpec(kind="line", times_s=(1.0, 21.0), yaw="given", points=((0, 0, 0), (0, 1.5, 0)))
    robots = tuple(
        RobotSpec(f"r{i}", UNPLACED, 0.0, (x, -1.2, math.pi / 2), 0.0) for i, x in ((1, -0.3), (2, 0.3))
    )
    team = placed_team(replace(scenario, trajectory=sideways, robots=robots), PUSHER_WIDTH_M)
    assert [r.face for r in team] == ["-y", "-y"]  # the face the motion to come pushes on, not -x at rest
    side = face(scenario.object.footprint_about_p(), "-y")
    # each nearest its start (the box is at the origin, unturned): they do not cross
    assert side.point(team[0].offset_m)[0] < -0.1 and side.point(team[1].offset_m)[0] > 0.1
