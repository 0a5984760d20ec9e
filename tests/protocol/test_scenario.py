"""Scenario files: the built-ins load, and every kind of invalid input is rejected naming its TOML path."""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

import scenarios
from protocol.errors import ScenarioError
from protocol.scenario import (
    LoadDrop,
    ObjectSpec,
    RobotSpec,
    TerrainPatch,
    load_scenario,
    parse_scenario,
)
from scenarios import builtin_path

Document = dict[str, Any]
Mutation = Callable[[Document], None]


def heavy_join() -> Document:
    """The documented example scenario as a decoded TOML document."""
    return {
        "name": "heavy_join",
        "duration": 30.0,
        "seed": 0,
        "object": {
            "shape": "box",
            "size": [1.0, 0.6, 0.4],
            "mass": 18.0,
            "com_offset": [0.15, -0.05],
            "inertia": [1.2, 2.0, 2.1],
            "reference_point": [-0.5, 0.0],
            "initial_pose": [0.0, 0.0, 0.0],
        },
        "terrain": [{"friction": 0.3, "region": [-10.0, 10.0, -10.0, 10.0]}],
        "trajectory": {
            "kind": "waypoints",
            "points": [[0.0, 0.0, 0.0], [3.0, 0.5, 0.3]],
            "times": [0.0, 25.0],
            "yaw": "given",
        },
        "robot": [
            {
                "id": "r1",
                "face": "-x",
                "offset": 0.2,
                "start": [-2.0, 1.0, 0.0],
                "join_at": 0.0,
                "leave_at": 20.0,
            }
        ],
        "event": [
            {"at": 5.0, "kind": "drop_load", "mass": 2.0, "position": [0.1, 0.1], "size": [0.2, 0.2, 0.2]}
        ],
    }


ARC = {
    "kind": "arc",
    "center": [0.0, 1.0],
    "radius": 1.0,
    "start_angle": -1.5,
    "sweep": 1.0,
    "times": [0.0, 20.0],
}
FIGURE8 = {"kind": "figure8", "center": [0.0, 0.0], "amplitude": [1.0, 0.5], "times": [0.0, 20.0], "laps": 1}


def setting(*path_and_value: Any) -> Mutation:
    """A mutation that sets the value at a path of keys and indices, e.g. setting("robot", 0, "id", "x")."""
    *path, value = path_and_value

    def mutate(document: Document) -> None:
        target: Any = document
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value

    return mutate


def removing(*path: Any) -> Mutation:
    def mutate(document: Document) -> None:
        target: Any = document
        for key in path[:-1]:
            target = target[key]
        del target[path[-1]]

    return mutate


def adding_robot(**robot: Any) -> Mutation:
    return lambda document: document["robot"].append(robot)


NAN, INF = math.nan, math.inf
SECOND_R1 = {"id": "r1", "face": "+x", "offset": 0.0, "start": [2.0, 0.0, 3.1], "join_at": 0.0}

# (mutation of heavy_join, expected field, fragment of the problem)
INVALID = {
    # unknown keys
    "unknown top-level key": (setting("colour", "red"), "colour", "unknown key"),
    "unknown object key": (
        setting("object", "colour", "red"),
        "object.colour",
        "unknown key (allowed: shape",
    ),
    "unknown robot key": (setting("robot", 0, "speed", 1.0), "robot[0].speed", "unknown key"),
    "unknown terrain key": (setting("terrain", 0, "mu", 1.0), "terrain[0].mu", "unknown key"),
    "unknown event key": (setting("event", 0, "colour", "red"), "event[0].colour", "unknown key"),
    "key of another trajectory kind": (
        setting("trajectory", "radius", 1.0),
        "trajectory.radius",
        "unknown key",
    ),
    # missing keys
    "missing duration": (removing("duration"), "duration", "missing required key"),
    "missing object mass": (removing("object", "mass"), "object.mass", "missing required key"),
    "robot face without offset": (removing("robot", 0, "face"), "robot[0].face", "needed with offset"),
    "robot offset without face": (removing("robot", 0, "offset"), "robot[0].offset", "needed with face"),
    "missing trajectory times": (removing("trajectory", "times"), "trajectory.times", "missing required key"),
    "missing trajectory kind": (removing("trajectory", "kind"), "trajectory.kind", "missing required key"),
    "missing terrain": (removing("terrain"), "terrain", "missing required key"),
    "missing arc sweep": (
        setting("trajectory", {key: value for key, value in ARC.items() if key != "sweep"}),
        "trajectory.sweep",
        "missing required key",
    ),
    # wrong types
    "string duration": (setting("duration", "30"), "duration", "expected a number, got str"),
    "bool mass": (setting("object", "mass", True), "object.mass", "expected a number, got bool"),
    "float seed": (setting("seed", 1.5), "seed", "expected an integer, got float"),
    "int robot id": (setting("robot", 0, "id", 3), "robot[0].id", "expected a string, got int"),
    "object not a table": (setting("object", [1.0]), "object", "expected a table, got list"),
    "robot not an array": (setting("robot", {"id": "r1"}), "robot", "expected an array of tables"),
    "string in vector": (setting("robot", 0, "start", [-2.0, "a", 0.0]), "robot[0].start[1]", "got str"),
    "number as vector": (setting("object", "size", 1.0), "object.size", "expected 3 numbers, got float"),
    "point not a list": (
        setting("trajectory", "points", [[0, 0, 0], "x"]),
        "trajectory.points[1]",
        "got str",
    ),
    # wrong lengths
    "short start": (setting("robot", 0, "start", [-2.0, 1.0]), "robot[0].start", "expected 3 numbers, got 2"),
    "long com": (
        setting("object", "com_offset", [0, 0, 0]),
        "object.com_offset",
        "expected 2 numbers, got 3",
    ),
    "short region": (setting("terrain", 0, "region", [0, 1, 0]), "terrain[0].region", "expected 4 numbers"),
    "short point": (setting("trajectory", "points", [[0, 0, 0], [1, 1]]), "trajectory.points[1]", "got 2"),
    # NaN and infinity
    "nan mass": (setting("object", "mass", NAN), "object.mass", "must be finite, got nan"),
    "inf friction": (setting("terrain", 0, "friction", INF), "terrain[0].friction", "must be finite"),
    "nan in vector": (setting("robot", 0, "start", [NAN, 0, 0]), "robot[0].start[0]", "must be finite"),
    "inf time": (setting("trajectory", "times", [0.0, INF]), "trajectory.times[1]", "must be finite"),
    # out of range, each numeric field
    "zero duration": (setting("duration", 0.0), "duration", "must be in (0, 3600], got 0.0"),
    "duration too long": (setting("duration", 3601.0), "duration", "must be in (0, 3600]"),
    "negative seed": (setting("seed", -1), "seed", "must be >= 0, got -1"),
    "zero size": (setting("object", "size", [0.0, 0.6, 0.4]), "object.size[0]", "must be in (0, 10]"),
    "huge size": (setting("object", "size", [1.0, 0.6, 10.5]), "object.size[2]", "must be in (0, 10]"),
    "zero mass": (setting("object", "mass", 0.0), "object.mass", "must be in (0, 1000]"),
    "huge mass": (setting("object", "mass", 1000.5), "object.mass", "must be in (0, 1000]"),
    "zero inertia": (setting("object", "inertia", [0.0, 2.0, 2.0]), "object.inertia[0]", "must be > 0"),
    "zero friction": (setting("terrain", 0, "friction", 0.0), "terrain[0].friction", "must be in (0, 5]"),
    "negative friction": (setting("terrain", 0, "friction", -1.0), "terrain[0].friction", "(0, 5], got -1.0"),
    "huge friction": (setting("terrain", 0, "friction", 5.5), "terrain[0].friction", "must be in (0, 5]"),
    "empty region": (setting("terrain", 0, "region", [1, 1, 0, 1]), "terrain[0].region", "x_min < x_max"),
    "negative join": (setting("robot", 0, "join_at", -1.0), "robot[0].join_at", "must be >= 0"),
    "join at the end": (
        setting("robot", [{**SECOND_R1, "join_at": 30.0}]),
        "robot[0].join_at",
        "must be < duration (30.0), got 30.0",
    ),
    "negative event time": (setting("event", 0, "at", -1.0), "event[0].at", "must be >= 0"),
    "event after the end": (setting("event", 0, "at", 31.0), "event[0].at", "must be in [0, 30]"),
    "zero load mass": (setting("event", 0, "mass", 0.0), "event[0].mass", "must be in (0, 100]"),
    "huge load mass": (setting("event", 0, "mass", 101.0), "event[0].mass", "must be in (0, 100]"),
    "zero load size": (
        setting("event", 0, "size", [0.2, 0.0, 0.2]),
        "event[0].size[1]",
        "must be in (0, 10]",
    ),
    "negative first time": (setting("trajectory", "times", [-1.0, 25.0]), "trajectory.times", "must be >= 0"),
    "zero radius": (setting("trajectory", {**ARC, "radius": 0.0}), "trajectory.radius", "must be > 0"),
    "zero sweep": (setting("trajectory", {**ARC, "sweep": 0.0}), "trajectory.sweep", "must be nonzero"),
    "sweep in degrees": (
        setting("trajectory", {**ARC, "sweep": 30.0}),
        "trajectory.sweep",
        "must be at most one turn (|sweep| <= 2 pi), got 30: radians, not degrees",
    ),
    "zero amplitude": (
        setting("trajectory", {**FIGURE8, "amplitude": [1.0, 0.0]}),
        "trajectory.amplitude[1]",
        "must be > 0",
    ),
    "zero laps": (setting("trajectory", {**FIGURE8, "laps": 0}), "trajectory.laps", "must be >= 1"),
    # consistency
    "duplicate robot id": (adding_robot(**SECOND_R1), "robot[1].id", "duplicate id 'r1'"),
    "bad robot id": (setting("robot", 0, "id", "R1"), "robot[0].id", "must match"),
    "bad face": (setting("robot", 0, "face", "x"), "robot[0].face", "must be one of '-x', '+x', '-y', '+y'"),
    "offset at the face's end": (setting("robot", 0, "offset", 0.3), "robot[0].offset", "must be < 0.3"),
    "offset beyond a y face": (
        adding_robot(id="r2", face="+y", offset=-0.55, start=[0, 2, 0], join_at=0.0),
        "robot[1].offset",
        "must be < 0.5",
    ),
    "reference point outside": (
        setting("object", "reference_point", [-0.6, 0.0]),
        "object.reference_point",
        "outside the footprint",
    ),
    "com outside": (
        setting("object", "com_offset", [0.15, 0.31]),
        "object.com_offset",
        "outside the footprint",
    ),
    "load outside": (
        setting("event", 0, "position", [0.6, 0.0]),
        "event[0].position",
        "outside the footprint",
    ),
    "equal times": (setting("trajectory", "times", [5.0, 5.0]), "trajectory.times", "strictly increasing"),
    "decreasing times": (
        setting("trajectory", "times", [5.0, 1.0]),
        "trajectory.times",
        "strictly increasing",
    ),
    "times per point": (
        setting("trajectory", "times", [0.0, 1.0, 2.0]),
        "trajectory.times",
        "expected 2 times",
    ),
    "line of three": (
        setting("trajectory", {"kind": "line", "points": [[0, 0, 0]] * 3, "times": [0, 1, 2]}),
        "trajectory.points",
        "exactly 2",
    ),
    "arc times": (setting("trajectory", {**ARC, "times": [0, 1, 2]}), "trajectory.times", "expected 2"),
    "triangle inequality": (setting("object", "inertia", [1.0, 1.0, 3.0]), "object.inertia", "triangle"),
    "leave when joining": (setting("robot", 0, "join_at", 20.0), "robot[0].leave_at", "must be > join_at"),
    "leave before joining": (setting("robot", 0, "leave_at", -1.0), "robot[0].leave_at", "must be > join_at"),
    "bad shape": (setting("object", "shape", "sphere"), "object.shape", "must be one of 'box', 'composite'"),
    "part on a box": (
        setting("object", "part", [{"size": [0.3, 0.3, 0.2], "position": [0, 0, 0.3]}]),
        "object.part",
        "only allowed",
    ),
    "composite without parts": (setting("object", "shape", "composite"), "object.part", "at least one"),
    "bad trajectory kind": (setting("trajectory", "kind", "spiral"), "trajectory.kind", "must be one of"),
    "bad yaw mode": (setting("trajectory", "yaw", "free"), "trajectory.yaw", "must be one of 'given'"),
    "yaw0 with tangent yaw": (
        setting("trajectory", {**ARC, "yaw": "tangent", "yaw0": 1.0}),
        "trajectory.yaw0",
        'only used with yaw = "given"',
    ),
    "bad event kind": (setting("event", 0, "kind", "push"), "event[0].kind", "must be one of 'drop_load'"),
    "no terrain": (setting("terrain", []), "terrain", "at least one"),
    "no robot": (setting("robot", []), "robot", "at least one"),
}


def test_example_document_is_valid() -> None:
    assert parse_scenario(heavy_join()).name == "heavy_join"


@pytest.mark.parametrize(("mutation", "field", "fragment"), INVALID.values(), ids=INVALID.keys())
def test_invalid_document_is_rejected_naming_the_field(mutation: Mutation, field: str, fragment: str) -> None:
    document = copy.deepcopy(heavy_join())
    mutation(document)
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(document)
    assert caught.value.field == field
    assert fragment in caught.value.problem


def test_invalid_composite_part_is_named_with_its_index() -> None:
    document = heavy_join()
    document["object"]["shape"] = "composite"
    document["object"]["part"] = [
        {"size": [0.3, 0.3, 0.2], "position": [0.2, 0.1, 0.3]},
        {"size": [0.3, -1.0, 0.2], "position": [0.0, 0.0, 0.3]},
    ]
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(document)
    assert caught.value.field == "object.part[1].size[1]"


def test_composite_object_keeps_its_parts() -> None:
    document = heavy_join()
    document["object"]["shape"] = "composite"
    document["object"]["part"] = [{"size": [0.3, 0.3, 0.2], "position": [0.2, 0.1, 0.3]}]
    assert parse_scenario(document).object.parts[0].position == (0.2, 0.1, 0.3)


def test_error_notes_the_source() -> None:
    document = heavy_join()
    document["seed"] = -1
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(document, source="my_run.toml")
    assert "in my_run.toml" in caught.value.__notes__


@pytest.mark.parametrize("name", scenarios.builtin_names())
def test_builtin_scenario_loads_by_name(name: str) -> None:
    assert load_scenario(scenarios.resolve(name)).name == name


def test_builtin_names_include_the_demos() -> None:
    assert {"push_line", "heavy_join", "three_pushers"} <= set(scenarios.builtin_names())


def test_loading_by_path_equals_loading_by_name() -> None:
    assert load_scenario(scenarios.resolve("push_line")) == load_scenario(builtin_path("push_line"))


def test_heavy_join_starts_with_two_robots_and_a_third_joins_later() -> None:
    for name in ("heavy_join", "heavy_join_pusher"):
        scenario = load_scenario(builtin_path(name))
        assert scenario.object.mass_kg == 18.0
        first, second, third = (r.join_at_s for r in scenario.robots)
        assert first == second == 0.0 < third


def test_three_pushers_has_grippy_ground_past_x_0_6() -> None:
    scenario = load_scenario(builtin_path("three_pushers"))
    assert (scenario.friction_at(0.5, 0.0), scenario.friction_at(0.7, 0.0)) == (0.3, 0.8)


def test_unknown_builtin_name_lists_the_valid_names() -> None:
    with pytest.raises(ScenarioError) as caught:
        load_scenario(builtin_path("no_such_scenario"))
    assert caught.value.field == "scenario"
    assert "no_such_scenario" in caught.value.problem
    assert all(name in caught.value.problem for name in scenarios.builtin_names())


def test_toml_syntax_error_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\nduration = \n', encoding="utf-8")
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    assert caught.value.field == str(path)
    assert "TOML syntax error" in caught.value.problem


def test_missing_file_names_the_path(tmp_path: Path) -> None:
    path = tmp_path / "absent.toml"
    with pytest.raises(ScenarioError) as caught:
        load_scenario(str(path))
    assert caught.value.field == str(path)
    assert "No such file" in caught.value.problem


def test_vectors_become_tuples_of_floats() -> None:
    document = heavy_join()
    document["robot"][0]["start"] = [-2, 1, 0]
    start = parse_scenario(document).robots[0].start
    assert start == (-2.0, 1.0, 0.0)
    assert isinstance(start, tuple)
    assert all(type(x) is float for x in start)


def test_events_are_sorted_by_time() -> None:
    document = heavy_join()
    document["event"] = [
        {"at": 9.0, "kind": "drop_load", "mass": 1.0, "position": [0.0, 0.0]},
        {"at": 2.0, "kind": "drop_load", "mass": 3.0, "position": [0.0, 0.0]},
    ]
    assert [event.mass_kg for event in parse_scenario(document).events] == [3.0, 1.0]


def test_load_size_defaults_to_20_cm_cube() -> None:
    document = heavy_join()
    del document["event"][0]["size"]
    assert parse_scenario(document).events[0].size == (0.2, 0.2, 0.2)


def test_default_inertia_is_the_solid_box_formula() -> None:
    document = heavy_join()
    del document["object"]["inertia"]
    m, (x, y, z) = 18.0, (1.0, 0.6, 0.4)
    expected = (m * (y**2 + z**2) / 12, m * (x**2 + z**2) / 12, m * (x**2 + y**2) / 12)
    assert parse_scenario(document).object.inertia == pytest.approx(expected, rel=1e-15)


def test_flat_plate_inertia_is_accepted_despite_rounding() -> None:
    # Izz = Ixx + Iyy exactly for a flat plate, but these floats give 2 Izz > Ixx + Iyy + Izz by 3e-18.
    m, x, y = 3.0, 0.1, 0.3
    plate = (m * y * y / 12, m * x * x / 12, m * (x * x + y * y) / 12)
    obj = ObjectSpec("box", (x, y, 0.01), m, (0.0, 0.0), plate, (0.0, 0.0), (0.0, 0.0, 0.0))
    assert obj.inertia == plate


def test_friction_at_overlapping_patches_is_the_later_patch() -> None:
    document = heavy_join()
    document["terrain"].append({"friction": 0.9, "region": [0.0, 1.0, 0.0, 1.0]})
    document["terrain"].append({"friction": 0.5, "region": [0.5, 2.0, 0.5, 2.0]})
    scenario = parse_scenario(document)
    assert (scenario.friction_at(0.2, 0.2), scenario.friction_at(0.7, 0.7), scenario.friction_at(5, 5)) == (
        0.9,
        0.5,
        0.3,
    )


def test_friction_outside_every_patch_is_none() -> None:
    assert parse_scenario(heavy_join()).friction_at(10.5, 0.0) is None


def test_terrain_patch_contains_its_edge() -> None:
    patch = TerrainPatch(0.5, (0.0, 1.0, 0.0, 1.0))
    assert patch.contains(1.0, 0.0)
    assert not patch.contains(1.0 + 1e-9, 0.5)


def test_footprint_about_p_is_relative_to_the_reference_point() -> None:
    obj = parse_scenario(heavy_join()).object  # 1.0 x 0.6 box, p at (-0.5, 0)
    assert obj.footprint_about_p() == pytest.approx((0.0, 1.0, -0.3, 0.3))


def test_reference_point_on_the_edge_is_allowed() -> None:
    assert parse_scenario(heavy_join()).object.reference_point == (-0.5, 0.0)


def test_with_overrides_replaces_seed_and_duration() -> None:
    scenario = parse_scenario(heavy_join()).with_overrides(seed=7, duration_s=12.0)
    assert (scenario.seed, scenario.duration_s) == (7, 12.0)


def test_with_overrides_keeps_what_is_not_given() -> None:
    scenario = parse_scenario(heavy_join())
    assert scenario.with_overrides() == scenario


def test_with_overrides_validates() -> None:
    with pytest.raises(ScenarioError, match=r"^duration: must be in \(0, 3600\], got -1"):
        parse_scenario(heavy_join()).with_overrides(duration_s=-1.0)
    with pytest.raises(ScenarioError, match=r"^seed: must be >= 0"):
        parse_scenario(heavy_join()).with_overrides(seed=-1)


def test_constructor_rejects_a_bad_value_naming_the_key() -> None:
    with pytest.raises(ScenarioError) as caught:
        LoadDrop(at_s=1.0, mass_kg=-2.0, position=(0.0, 0.0))
    assert caught.value.field == "mass"


def test_scenario_constructor_checks_robots_against_the_object() -> None:
    scenario = parse_scenario(heavy_join())
    robot = RobotSpec("r2", "-x", 0.31, (-2.0, 0.0, 0.0), join_at_s=0.0)  # the -x face is 0.6 m long
    with pytest.raises(ScenarioError) as caught:
        dataclasses.replace(scenario, robots=(*scenario.robots, robot))
    assert caught.value.field == "robot[1].offset"


def test_a_trajectory_ending_after_the_duration_is_an_error_naming_its_last_time() -> None:
    doc = heavy_join()
    doc["duration"] = 20.0  # the path's last waypoint is at 25 s
    from protocol.scenario import check_trajectory_ends_in_time

    scenario = parse_scenario(doc)  # loads: a run may be cut short on purpose
    with pytest.raises(
        ScenarioError, match=r"trajectory\.times\[1\]: the trajectory ends at 25 s, after the "
    ):
        check_trajectory_ends_in_time(scenario)


@pytest.mark.system  # quadteam.cli imports mujoco, whose first import probes GLFW in a subprocess
def test_quadteam_run_refuses_a_file_whose_trajectory_ends_after_its_duration_before_starting_anything(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    from quadteam.cli import main

    from helpers.worlds import write_scenario

    path = write_scenario(tmp_path / "short.toml", duration=5.0)  # its line ends at 4 s
    path.write_text(path.read_text().replace("duration = 5.0", "duration = 2.0"))
    assert main(["run", str(path), "--robots", "pusher", "--out", str(tmp_path / "run")]) == 2
    assert (
        "trajectory.times[1]: the trajectory ends at 4 s, after the scenario's duration (2 s)" in caplog.text
    )
    assert not (tmp_path / "run").exists()


def test_a_scenario_file_may_name_its_robot_kind() -> None:
    from protocol.robot_kind import Kind

    data = heavy_join()
    assert parse_scenario(data).robot_kind is None
    data["robot_kind"] = "pusher"
    assert parse_scenario(data).robot_kind is Kind.PUSHER
    assert load_scenario(scenarios.builtin_path("three_pushers")).robot_kind is Kind.PUSHER


def test_an_unknown_robot_kind_in_a_scenario_file_is_refused_naming_the_key() -> None:
    data = heavy_join()
    data["robot_kind"] = "b2"
    with pytest.raises(ScenarioError, match=r"^robot_kind: must be one of 'pusher', 'a1', got 'b2'"):
        parse_scenario(data)


def test_a_run_takes_the_kind_its_scenario_names_unless_a_flag_names_one() -> None:
    from protocol.robot_kind import Kind
    from quadteam.team.run import team_kind

    pushers = load_scenario(scenarios.builtin_path("three_pushers"))
    assert team_kind(pushers, None) is Kind.PUSHER
    assert team_kind(pushers, "a1") is Kind.A1
    assert team_kind(replace(pushers, robot_kind=None), None) is Kind.A1


@pytest.mark.parametrize("name", scenarios.builtin_names())
def test_the_writer_gives_text_the_reader_reads_back_as_the_same_scenario(name: str) -> None:
    from protocol.scenario import scenario_toml

    scenario = load_scenario(builtin_path(name))
    assert parse_scenario(tomllib.loads(scenario_toml(scenario))) == scenario


def test_the_writer_keeps_an_inertia_that_is_not_a_solid_boxs() -> None:
    from protocol.scenario import scenario_toml

    scenario = parse_scenario(heavy_join())  # inertia given: its COM is off centre
    text = scenario_toml(scenario, "# a header")
    assert text.startswith("# a header\n") and "inertia = " in text
    assert parse_scenario(tomllib.loads(text)) == scenario


def test_a_built_in_name_is_resolved_by_the_catalogue_not_by_the_reader() -> None:
    assert scenarios.resolve("push_line") == builtin_path("push_line")
    assert scenarios.resolve("mine.toml") == Path("mine.toml")
    with pytest.raises(ScenarioError, match=r"^push_line: cannot read scenario file"):
        load_scenario("push_line")


def _with_late_robot(document: Document) -> Document:
    document["robot"].append(
        {"id": "r2", "face": "-x", "offset": -0.2, "start": [-2.0, -1.0, 0.0], "join_at": 12.0}
    )
    return document


def test_a_shorter_duration_cuts_the_events_joins_and_leaves_after_it() -> None:
    from protocol.scenario import cut_notes

    written = parse_scenario(_with_late_robot(heavy_join()))  # a load at 5 s, r1 leaves at 20, r2 joins at 12
    cut = written.with_overrides(duration_s=4.0)
    assert cut.duration_s == 4.0 and cut.events == ()
    assert [r.id for r in cut.robots] == ["r1"] and cut.robots[0].leave_at_s is None
    assert cut_notes(written, cut) == [
        "robot r1 leaves at 20 s: stays to the end",
        "robot r2 joins at 12 s: not run",
        "load of 2 kg dropped at 5 s: not dropped",
    ]
    kept = written.with_overrides(duration_s=25.0)
    assert kept.robots == written.robots and kept.events == written.events
    assert cut_notes(written, kept) == []


def test_a_robot_without_face_and_offset_is_placed_by_the_coordinator_and_written_back_so() -> None:
    from protocol.scenario import scenario_toml
    from protocol.schema import UNPLACED

    document = heavy_join()
    del document["robot"][0]["face"], document["robot"][0]["offset"]
    scenario = parse_scenario(document)
    assert (scenario.robots[0].face, scenario.robots[0].offset_m) == (UNPLACED, 0.0)
    text = scenario_toml(scenario)
    assert "face" not in text.split("[[robot]]")[1].split("[[")[0]
    assert parse_scenario(tomllib.loads(text)) == scenario


def test_a_robot_without_a_face_may_not_name_an_offset() -> None:
    from protocol.scenario import RobotSpec
    from protocol.schema import UNPLACED

    with pytest.raises(ScenarioError, match="offset: a robot without a face is placed by the coordinator"):
        RobotSpec("r1", UNPLACED, 0.2, (-1.0, 0.0, 0.0), 0.0)
