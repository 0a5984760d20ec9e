"""The kinematic mirror behind ``quadteam view --mujoco``: robots attached and removed as they join and leave,
everything posed from the measured states (the viewer window itself needs a display, which tests lack)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from protocol.codec import encode
from protocol.messages import ObjectState, RobotState, WorldEvent
from quadteam.view.mirror import MujocoMirror
from robot_agent.kinds import mjcf_by_kind
from simulator.world import OBJECT_BODY

from helpers.worlds import scenario, write_log, write_scenario

MJCF = mjcf_by_kind()


def _state(robot_id: str, joint_q: tuple[float, ...], position=(0.0, 0.0, 0.3), quat=(1.0, 0.0, 0.0, 0.0)):
    n = len(joint_q)
    return RobotState(
        robot_id=robot_id, step=1, sim_time_s=0.002, base_position=position, base_quat=quat,
        base_lin_vel=(0.0,) * 3, base_ang_vel=(0.0,) * 3, joint_q=joint_q, joint_dq=(0.0,) * n,
        joint_tau=(0.0,) * n, foot_force=(), plate_force=(0.0,) * 3,
    )  # fmt: skip


def _body(mirror: MujocoMirror, name: str) -> np.ndarray:
    return mirror.data.xpos[mujoco.mj_name2id(mirror.model, mujoco.mjtObj.mjOBJ_BODY, name)]


def test_robots_are_attached_when_they_join_and_removed_when_they_leave_recompiling_the_world() -> None:
    mirror = MujocoMirror(scenario(), MJCF)
    empty = mirror.model
    mirror.on_message(WorldEvent(step=0, sim_time_s=0.0, kind="robot_joined", subject="r1",
                                 detail="pusher spawned at [-1.2, 0.0, 0.0]"))  # fmt: skip
    assert mirror.robots == ("r1",) and mirror.model is not empty
    joined = mirror.model
    mirror.on_message(WorldEvent(step=9, sim_time_s=0.018, kind="robot_left", subject="r1", detail="left"))
    assert mirror.robots == () and mirror.model is not joined


def test_the_object_and_the_robots_are_posed_from_their_measured_states() -> None:
    mirror = MujocoMirror(scenario(object={"reference_point": [-0.4, 0.0]}), MJCF)
    mirror.on_message(
        ObjectState(step=1, sim_time_s=0.002, pose=(1.0, 2.0, math.pi / 2), velocity=(0.0,) * 3)
    )
    # an A1 that joined before the view started: told by its 12 joint angles
    knee = 2
    legs = tuple(1.0 if i == knee else 0.0 for i in range(12))
    mirror.on_message(_state("r7", legs, position=(-1.5, 0.5, 0.31)))
    mirror.pose()
    assert mirror.robots == ("r7",)
    # p at the box's -x edge, the box turned 90 degrees: its centre is 0.4 m along world +y from p
    assert _body(mirror, OBJECT_BODY) == pytest.approx([1.0, 2.4, 0.2])
    slot_root = mirror.model.body(mirror.slot("r7").root_body).name
    assert _body(mirror, slot_root) == pytest.approx([-1.5, 0.5, 0.31])
    qpos = mirror.data.qpos[mirror.slot("r7").qpos_adr]
    assert qpos.tolist() == list(legs)


@pytest.mark.system
def test_a_still_of_a_recorded_run_is_rendered_offscreen_from_its_log(tmp_path: Path) -> None:
    write_scenario(tmp_path / "scenario.toml", duration=2.0)
    joined = WorldEvent(
        step=0, sim_time_s=0.0, kind="robot_joined", subject="r1", detail="pusher at (-1.3, 0)"
    )
    states = [ObjectState(step=i, sim_time_s=0.002 * i, pose=(0.001 * i, 0.0, 0.0), velocity=(0.5, 0.0, 0.0))
              for i in range(0, 500, 50)]  # fmt: skip
    robot = _state("r1", (-1.0, 0.0, 0.0))
    records = [("qt/world/events", encode(joined)), ("qt/robot/r1/state", encode(robot))]
    write_log(tmp_path / "run.mcap", [*records, *(("qt/object/state", encode(s)) for s in states)])
    out = tmp_path / "still.png"
    command = [sys.executable, "-m", "quadteam.view.still", str(tmp_path), "--at", "0.5", "--out", str(out)]
    done = subprocess.run(command, env={**os.environ, "MUJOCO_GL": "egl"}, capture_output=True, timeout=120)
    if done.returncode != 0 and b"gl" in done.stderr.lower():
        pytest.skip(f"no offscreen rendering here: {done.stderr.decode()[-300:]}")
    assert done.returncode == 0, done.stderr.decode()
    assert b"1280 x 720 at t = 0.5 s" in done.stdout
    from PIL import Image

    picture = np.asarray(Image.open(out))
    assert picture.shape == (720, 1280, 3) and picture.std() > 5
    bad = subprocess.run([*command[:4], str(tmp_path / "nowhere"), "--at", "1", "--out", str(out)],
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert bad.returncode == 2 and "still:" in bad.stderr and "nowhere" in bad.stderr
