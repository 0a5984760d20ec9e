"""A picture of a recorded run at one instant, rendered offscreen by MuJoCo from its log.

    MUJOCO_GL=egl python -m quadteam.view.still RUN_DIR --at 10 --out picture.png

The run's messages up to ``--at`` s of simulated time are fed to a :class:`MujocoMirror` (the robots
attached as they joined, everything at its measured pose), then one frame is rendered with the video's
camera (:mod:`simulator.video`: framing the team from behind, the desired pose as a translucent ghost).
The README's picture is made this way. Needs EGL (``MUJOCO_GL=egl``) and Pillow (from matplotlib).
"""

from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import numpy as np

from protocol.errors import FieldError
from protocol.messages import ObjectState, PathPlan
from protocol.process import Parser, number
from protocol.scenario import load_scenario
from quadteam.recording.recorder import LogError, decoded, read_records
from quadteam.report.metrics import desired_path
from quadteam.view.mirror import MujocoMirror
from robot_agent.kinds import mjcf_by_kind
from simulator.video import VideoConfig, add_ghost, frame_team


def render_still(run_dir: Path, at_s: float, config: VideoConfig | None = None) -> np.ndarray:
    """The frame (height, width, 3) uint8 of ``run_dir``'s run at ``at_s`` s of simulated time.

    Raises LogError when the run's log cannot be read, FieldError when its scenario cannot.
    """
    config = config or VideoConfig()
    scenario = load_scenario(run_dir / "scenario.toml")
    mirror = MujocoMirror(scenario, mjcf_by_kind())
    plans: list[PathPlan] = []
    for message in decoded(read_records(run_dir / "run.mcap")):
        if isinstance(message, ObjectState) and message.sim_time_s > at_s:
            break
        if isinstance(message, PathPlan):
            plans.append(message)
        mirror.on_message(message)
    mirror.pose()
    model = mirror.model
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, config.width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, config.height)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.elevation, camera.azimuth = config.elevation_deg, config.azimuth_deg
    frame_team(camera, model, mirror.data, [mirror.slot(r).root_body for r in mirror.robots], config, False)
    with mujoco.Renderer(model, config.height, config.width) as renderer:
        renderer.update_scene(mirror.data, camera)
        add_ghost(renderer.scene, scenario, desired_path(scenario, plans).sample(at_s).q)
        return renderer.render()


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python -m quadteam.view.still", description=__doc__)
    parser.add_argument("run", type=Path, help="a run folder (run.mcap and scenario.toml)")
    parser.add_argument("--at", type=number(float, 0), required=True, help="simulated time of the picture, s")
    parser.add_argument("--out", type=Path, required=True, help="the PNG to write")
    args = parser.parse_args(argv)
    try:
        frame = render_still(args.run, args.at)
    except (LogError, FieldError) as exc:
        print(f"still: {exc}", file=sys.stderr)
        return 2
    from PIL import Image

    Image.fromarray(frame).save(args.out)
    print(f"{args.out}: {frame.shape[1]} x {frame.shape[0]} at t = {args.at:g} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
