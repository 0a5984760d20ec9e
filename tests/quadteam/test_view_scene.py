"""The Foxglove scene drawn from a team's messages (quadteam/view/scene.py), decoded with google.protobuf from
the schemas foxglove-sdk ships, so each check reads the bytes a Foxglove client would get."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("foxglove", reason="the Foxglove scene needs the 'view' extra (foxglove-sdk)")
from foxglove.messages import FrameTransforms, SceneUpdate

from protocol.errors import FieldError
from protocol.messages import Allocation, CoordinatorLog, ObjectState, RobotAllocation, RobotState, WorldEvent
from quadteam.view.layout import layout_json
from quadteam.view.scene import ARROW_M_PER_N, ESTIMATES_SCHEMA, FORCES_SCHEMA, TRACKING_SCHEMA, TeamScene
from quadteam.view.shapes import RobotShapes
from robot_agent.a1.description import a1_mjcf, joint_names
from robot_agent.kinds import mjcf_by_kind
from robot_agent.pusher.description import pusher_mjcf

from helpers.foxglove_decode import as_dict, decoder
from helpers.worlds import scenario

SCENE = decoder(SceneUpdate.get_schema().name, SceneUpdate.get_schema().data)
TRANSFORMS = decoder(FrameTransforms.get_schema().name, FrameTransforms.get_schema().data)
MJCF = mjcf_by_kind()


def _object(step: int, pose: tuple[float, float, float]) -> ObjectState:
    return ObjectState(step=step, sim_time_s=0.002 * step, pose=pose, velocity=(0.0, 0.0, 0.0))


def _robot(
    robot_id: str, step: int, joint_q: tuple[float, ...], position=(-1.0, 0.0, 0.3), quat=(1, 0, 0, 0)
):
    n = len(joint_q)
    return RobotState(
        robot_id=robot_id, step=step, sim_time_s=0.002 * step, base_position=position, base_quat=quat,
        base_lin_vel=(0.0, 0.0, 0.0), base_ang_vel=(0.0, 0.0, 0.0), joint_q=joint_q, joint_dq=(0.0,) * n,
        joint_tau=(0.0,) * n, foot_force=(), plate_force=(0.0, 0.0, 0.0),
    )  # fmt: skip


def _joined(robot_id: str, kind: str) -> WorldEvent:
    return WorldEvent(
        step=0, sim_time_s=0.0, kind="robot_joined", subject=robot_id, detail=f"{kind} at (-1, 0)"
    )


def _entities(scene: TeamScene, stamp_ns: int = 0) -> tuple[dict[str, dict[str, Any]], list[str]]:
    update = as_dict(SCENE, scene.frame(stamp_ns).scene.encode())
    return {e["id"]: e for e in update["entities"]}, [d["id"] for d in update["deletions"]]


def test_the_object_box_follows_the_measured_pose_of_p_with_quaternions_w_last() -> None:
    # p at the box's -x edge: the box's centre lies 0.4 m ahead of p along the object's heading
    scene = TeamScene(scenario(object={"reference_point": [-0.4, 0.0]}), MJCF)
    scene.on_message(_object(10, (1.0, 2.0, math.pi / 2)))
    entities, _ = _entities(scene)
    (cube,) = entities["object"]["cubes"]
    assert cube["pose"]["position"] == pytest.approx({"x": 1.0, "y": 2.4, "z": 0.2})
    assert cube["pose"]["orientation"] == pytest.approx(
        {"x": 0.0, "y": 0.0, "z": math.sin(math.pi / 4), "w": math.cos(math.pi / 4)}
    )
    assert cube["size"] == pytest.approx({"x": 0.8, "y": 0.6, "z": 0.4})
    tf = as_dict(TRANSFORMS, scene.frame(0).transforms.encode())["transforms"][0]
    assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("world", "object")
    assert tf["translation"] == pytest.approx({"x": 1.0, "y": 2.0, "z": 0.0})


def test_a_robot_appears_when_it_reports_and_is_deleted_when_it_leaves() -> None:
    scene = TeamScene(scenario(), MJCF)
    scene.on_message(_object(1, (0.0, 0.0, 0.0)))
    scene.on_message(_joined("r1", "pusher"))
    scene.on_message(_robot("r1", 1, (0.0, 0.0, 0.0)))
    entities, deletions = _entities(scene)
    assert "robot/r1" in entities and deletions == []
    assert len(entities["robot/r1"]["cubes"]) == 2  # the pusher's MJCF: a body and its plate
    dropped = WorldEvent(step=2, sim_time_s=0.004, kind="robot_dropped", subject="r1", detail="missed 2")
    scene.on_message(dropped)  # out of the barrier, still in the world
    assert "robot/r1" in _entities(scene)[0]
    scene.on_message(WorldEvent(step=2, sim_time_s=0.004, kind="robot_left", subject="r1", detail="left"))
    entities, deletions = _entities(scene)
    assert "robot/r1" not in entities and deletions == ["robot/r1"]
    assert _entities(scene)[1] == []  # deleted once


def test_a_robot_that_joined_before_the_view_started_is_told_by_its_joint_count() -> None:
    scene = TeamScene(scenario(), MJCF)
    scene.on_message(_object(1, (0.0, 0.0, 0.0)))
    scene.on_message(_robot("r7", 1, (0.0,) * len(joint_names())))  # no join event seen: an A1's 12 joints
    entities, _ = _entities(scene)
    assert len(entities["robot/r7"]["cylinders"]) == 8  # the A1's thighs and calves
    scene.on_message(_robot("r8", 1, (0.0,) * 5))  # no kind has 5 joints: counted, not drawn
    entities, _ = _entities(scene)
    assert "robot/r8" not in entities and scene.unknown_kind == 1
    scene.on_message(_joined("r9", "pusher"))
    scene.on_message(_robot("r9", 1, (0.0,) * 12))  # says pusher, has an A1's joints: counted, not drawn
    entities, _ = _entities(scene)
    assert "robot/r9" not in entities and "robot/r7" in entities and scene.unknown_kind == 3


def test_the_a1_is_drawn_at_its_measured_joint_angles_and_base_pose() -> None:
    shapes = RobotShapes(a1_mjcf())
    straight = _robot("r1", 0, (0.0,) * 12, position=(2.0, 1.0, 0.3))
    knee = 2  # FR knee: the calf and its foot swing, the trunk does not
    bent = _robot("r1", 0, tuple(1.2 if i == knee else 0.0 for i in range(12)), position=(2.0, 1.0, 0.3))

    def positions(state: RobotState, kind: str) -> np.ndarray:
        primitives = getattr(shapes.primitives(state), kind)
        message = SceneUpdate(entities=[_entity(kind, primitives)])
        cubes = as_dict(SCENE, message.encode())["entities"][0][kind]
        return np.array([[c["pose"]["position"][a] for a in "xyz"] for c in cubes])

    trunk_straight, trunk_bent = positions(straight, "cubes"), positions(bent, "cubes")
    assert trunk_straight[0] == pytest.approx([2.0, 1.0, 0.3], abs=0.05)
    np.testing.assert_allclose(trunk_bent, trunk_straight)
    moved = np.linalg.norm(positions(bent, "spheres") - positions(straight, "spheres"), axis=1)
    assert (moved > 0.05).sum() >= 1 and (moved < 1e-9).sum() >= 8  # one leg's foot moved, others did not
    # a base turned 90 degrees about z carries the whole robot round
    turned = _robot("r1", 0, (0.0,) * 12, position=(2.0, 1.0, 0.3),
                    quat=(math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)))  # fmt: skip
    offsets = positions(straight, "spheres") - [2.0, 1.0, 0.3]
    offsets_turned = positions(turned, "spheres") - [2.0, 1.0, 0.3]
    np.testing.assert_allclose(offsets_turned[:, 0], -offsets[:, 1], atol=1e-9)
    np.testing.assert_allclose(offsets_turned[:, 1], offsets[:, 0], atol=1e-9)
    trunk = SceneUpdate(entities=[_entity("cubes", shapes.primitives(turned).cubes)])
    orientation = as_dict(SCENE, trunk.encode())["entities"][0]["cubes"][0]["pose"]["orientation"]
    assert orientation == pytest.approx(
        {"x": 0.0, "y": 0.0, "z": math.sin(math.pi / 4), "w": math.cos(math.pi / 4)}
    )


def _entity(kind: str, primitives: list[Any]) -> Any:
    from foxglove.messages import SceneEntity

    return SceneEntity(id="probe", frame_id="world", **{kind: primitives})


def test_a_robot_state_with_the_wrong_joint_count_for_its_kind_is_refused_by_name() -> None:
    with pytest.raises(FieldError, match=r"robot_state\[r1\]\.joint_q: 12 joint angles, its kind has 3"):
        RobotShapes(pusher_mjcf()).primitives(_robot("r1", 0, (0.0,) * 12))


def test_an_allocated_force_is_an_arrow_whose_head_touches_its_contact_point() -> None:
    scene = TeamScene(scenario(), MJCF)
    scene.on_message(_object(1, (1.0, 0.0, math.pi / 2)))
    pushing = RobotAllocation(
        robot_id="r1", active=True, face="-x", force_n=30.0, direction_body=(1.0, 0.0),
        contact_point_body=(-0.4, 0.1), contact_offset_m=0.1,
    )  # fmt: skip
    idle = RobotAllocation(
        robot_id="r2", active=False, face="-x", force_n=0.0, direction_body=(1.0, 0.0),
        contact_point_body=(-0.4, -0.1), contact_offset_m=-0.1,
    )  # fmt: skip
    scene.on_message(Allocation(step=1, sim_time_s=0.002, robots=(pushing, idle)))
    entities, _ = _entities(scene)
    (arrow,) = entities["forces"]["arrows"]
    length = arrow["shaft_length"] + arrow["head_length"]
    assert length == pytest.approx(30.0 * ARROW_M_PER_N)
    # the object turned 90 degrees: body +x is world +y, body (-0.4, 0.1) is world (1 - 0.1, -0.4)
    tail = arrow["pose"]["position"]
    assert (tail["x"], tail["y"] + length) == pytest.approx((0.9, -0.4))
    (contact,) = entities["forces"]["spheres"]
    assert (contact["pose"]["position"]["x"], contact["pose"]["position"]["y"]) == pytest.approx((0.9, -0.4))


def test_the_plots_carry_the_tracking_error_and_the_estimates_of_the_coordinator() -> None:
    scene = TeamScene(scenario(), MJCF)
    assert scene.frame(0).tracking is None  # nothing from the coordinator yet
    scene.on_message(
        CoordinatorLog(
            step=50, sim_time_s=0.1, controller="adaptive", allocator="qp", desired_pose=(1.0, 0.0, 0.1),
            steer_rad=0.0, measured_pose=(0.7, 0.4, 0.0), composite_error=(0.0,) * 3,
            adaptation_error=(0.0,) * 3,
            wrench=(0.0,) * 3, wrench_achieved=(0.0,) * 3, residual=(0.0,) * 3,
            theta_hat=(4.5, 0.0, 0.0, 0.3), psi_hat=(12.0, 0.0, 0.0, 0.0, 0.0, 0.0), robots=("r1",),
            faces=("-x",), in_contact=(1.0,), force_n=(20.0,), force_limit_n=(36.0,), offset_m=(0.0,),
            solve_time_s=0.001, status="solved",
        )
    )  # fmt: skip
    frame = scene.frame(0)
    assert frame.tracking["position_error_m"] == pytest.approx(0.5)
    assert frame.tracking["yaw_error_rad"] == pytest.approx(-0.1)
    assert (frame.estimates["mass_kg"], frame.estimates["sliding_force_n"]) == (4.5, 12.0)
    assert frame.forces["robots"]["r1"] == {"allocated_n": 20.0, "limit_n": 36.0, "in_contact": 1.0,
                                            "pushed_n": None}  # fmt: skip
    entities, _ = _entities(scene)
    ghost = entities["desired"]["cubes"][0]["pose"]["position"]
    assert (ghost["x"], ghost["y"]) == pytest.approx((1.0, 0.0))


def test_the_static_scene_has_each_terrain_patch_and_the_whole_path() -> None:
    two_patches = [
        {"friction": 0.3, "region": [-5.0, 0.5, -5.0, 5.0]},
        {"friction": 0.8, "region": [0.5, 5.0, -5.0, 5.0]},
    ]
    scene = TeamScene(scenario(terrain=two_patches), MJCF)
    entities = {e["id"]: e for e in as_dict(SCENE, scene.static(0).encode())["entities"]}
    assert [c["size"]["x"] for c in entities["terrain"]["cubes"]] == pytest.approx([5.5, 4.5])
    assert [t["text"] for t in entities["terrain"]["texts"]] == ["mu 0.3", "mu 0.8"]
    points = entities["path"]["lines"][0]["points"]
    assert (points[0]["x"], points[-1]["x"]) == pytest.approx((0.0, 1.0))


def test_the_static_scene_stands_each_obstacle_where_the_simulator_does() -> None:
    course = [{"shape": "box", "center": [0.5, 1.0], "size": [0.6, 0.2], "yaw": 0.4},
              {"shape": "cylinder", "center": [2.0, -1.5], "radius": 0.3}]  # fmt: skip
    static = TeamScene(scenario(obstacle=course), MJCF).static(0).encode()
    entities = {e["id"]: e for e in as_dict(SCENE, static)["entities"]}
    (wall,), (pillar,) = entities["obstacles"]["cubes"], entities["obstacles"]["cylinders"]
    turn = wall["pose"]["orientation"]
    assert (wall["pose"]["position"]["x"], wall["pose"]["position"]["y"]) == pytest.approx((0.5, 1.0))
    assert (wall["size"]["x"], wall["size"]["y"], 2 * math.atan2(turn["z"], turn["w"])) == pytest.approx(
        (0.6, 0.2, 0.4)
    )
    assert (pillar["pose"]["position"]["x"], pillar["size"]["x"]) == pytest.approx((2.0, 0.6))
    no_course = as_dict(SCENE, TeamScene(scenario(), MJCF).static(0).encode())["entities"]
    assert "obstacles" not in {e["id"] for e in no_course}


def test_a_goal_run_shows_its_goal_and_each_plan_the_newest_one_bright() -> None:
    from dataclasses import replace

    from protocol.scenario import load_scenario
    from scenarios import builtin_path

    from helpers.messages_examples import EXAMPLES

    scene = TeamScene(load_scenario(builtin_path("through_gap")), MJCF)
    static = {e["id"]: e for e in as_dict(SCENE, scene.static(0).encode())["entities"]}
    assert "path" not in static
    goal = static["goal"]["cubes"][0]["pose"]["position"]
    assert (goal["x"], goal["y"]) == pytest.approx((2.6, 0.0))
    first = replace(EXAMPLES["path_plan"], times_s=(1.0, 27.0), points=(0.0, 0.0, 0.0, 2.6, 0.0, 0.0))
    again = replace(first, index=1, times_s=(12.0, 30.0), points=(1.0, 0.4, 0.0, 2.6, 0.0, 0.0))
    for message in (_object(0, (0.0, 0.0, 0.0)), first, again):
        scene.on_message(message)
    lines = {e["id"]: e for e in as_dict(SCENE, scene.frame(0).scene.encode())["entities"]}["plans"]["lines"]
    starts = [coordinate for line in lines for coordinate in (line["points"][0]["x"], line["points"][0]["y"])]
    assert starts == pytest.approx([0.0, 0.0, 1.0, 0.4])
    assert lines[0]["color"]["a"] < lines[1]["color"]["a"] == 1.0


def test_the_shipped_foxglove_layout_is_current_and_plots_only_fields_the_view_publishes() -> None:
    shipped = Path(__file__).parents[2] / "docs" / "foxglove" / "layout.json"
    assert shipped.read_text() == layout_json(), (
        "run: python -m quadteam.view.layout > docs/foxglove/layout.json"
    )
    schemas = {
        "/plots/tracking": TRACKING_SCHEMA,
        "/plots/estimates": ESTIMATES_SCHEMA,
        "/plots/forces": FORCES_SCHEMA,
    }
    values = re.findall(r'"value": "([^"]+)"', shipped.read_text())
    assert len(values) == 8
    for value in values:
        topic, field = value.split(".", 1)
        assert field.split(".")[0] in schemas[topic]["properties"], value
