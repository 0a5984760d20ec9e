"""``video.mp4`` of a run, rendered offscreen by MuJoCo in the simulator process.

A camera frames the team from behind and above: it looks at the centre of the object and the robots, from
far enough to keep them all in view, moving smoothly as they do; the desired pose of the object is drawn as a
translucent light-blue box (a user geom added to the scene); a text line at the top gives the simulated time
and the position error of p. Frames are encoded with imageio's ffmpeg plugin.

Rendering needs an OpenGL context without a display: ``MUJOCO_GL=egl`` in the simulator's environment (MuJoCo
reads it when first imported; ``quadteam run --video`` sets it) with, on Debian, the packages libegl1,
libegl-mesa0 and libgl1; encoding needs the Python packages imageio and imageio-ffmpeg
(``pip install 'quadteam[video]'``). When either is missing, :func:`open_video` says what to install and
returns None, and the run goes on without a video.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from protocol.errors import FieldError
from protocol.trajectory import Trajectory
from simulator.simulation import Simulation
from simulator.world import OBJECT_BODY

log = logging.getLogger("simulator")

INSTALL_HINT = (
    "to record a video, run the simulator with MUJOCO_GL=egl and install the system packages "
    "libegl1 libegl-mesa0 libgl1 (Debian: apt-get install libegl1 libegl-mesa0 libgl1) "
    "and the Python packages imageio imageio-ffmpeg (pip install 'quadteam[video]')"
)
GHOST_RGBA = np.array([0.3, 0.8, 1.0, 0.35], dtype=np.float32)  # light blue: stands out on the floor
FRAMING_PER_M = 1.8
"""camera distance added per metre between the team's centre and its farthest member"""
SMOOTHING = 0.15
"""fraction of the way to the new framing the camera moves each frame: no jumps when a robot joins"""


@dataclass(frozen=True, slots=True)
class VideoConfig:
    """Frame size (px), frame rate (frames per s of simulated time) and camera placement (m, deg)."""

    width: int = 1280
    height: int = 720
    fps: int = 25
    distance_m: float = 2.5
    """the closest the camera comes; it backs off to keep every robot in view (``FRAMING_PER_M``)"""
    elevation_deg: float = -30.0
    azimuth_deg: float = 45.0
    """the camera looks along this heading: 45 degrees, from behind a team that pushes towards +x"""

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 4096 and 16 <= self.height <= 4096):
            raise FieldError("width, height", f"must be in [16, 4096] px, got {self.width} x {self.height}")
        if self.width % 16 or self.height % 16:
            raise FieldError("width, height", f"must be multiples of 16 px, got {self.width} x {self.height}")
        if not 1 <= self.fps <= 120:
            raise FieldError("fps", f"must be in [1, 120], got {self.fps}")


class Video:
    """Renders the simulation every ``1 / fps`` s of simulated time and appends the frame to the file."""

    def __init__(self, sim: Simulation, path: Path, config: VideoConfig, writer: Any) -> None:
        import mujoco

        self._mujoco = mujoco
        self.sim = sim
        self.path = path
        self.config = config
        self._writer = writer
        # a goal's way is the coordinator's plan, which the simulator does not hear: no ghost then
        spec = sim.scenario.trajectory
        self._trajectory = Trajectory.from_spec(spec) if spec is not None else None
        self._every = max(1, round(1.0 / (config.fps * sim.control_period_s)))
        self._renderer: Any = None
        self._model: Any = None
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._camera.distance = config.distance_m
        self._camera.elevation = config.elevation_deg
        self._camera.azimuth = config.azimuth_deg
        self._framed = False
        self.frames = 0

    def _ensure_renderer(self) -> None:
        # a robot joining recompiles the model: the renderer must then be rebuilt for the new one
        if self._model is self.sim.model:
            return
        if self._renderer is not None:
            self._renderer.close()
        model = self.sim.model
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.config.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.config.height)
        self._renderer = self._mujoco.Renderer(model, self.config.height, self.config.width)
        self._model = model

    def _frame_team(self) -> None:
        sim = self.sim
        roots = [slot.root_body for slot in sim.robots.values()]
        frame_team(self._camera, sim.model, sim.data, roots, self.config, smooth=self._framed)
        self._framed = True  # glide from now on, so that a joining robot does not make the picture jump

    def on_tick(self, sim: Simulation) -> None:
        """Called after every control tick; renders one frame every ``1 / fps`` s."""
        if sim.step % self._every:
            return
        self._ensure_renderer()
        self._frame_team()
        self._renderer.update_scene(sim.data, self._camera)
        state = sim.object_state()
        if self._trajectory is not None:
            q_d = self._trajectory.sample(state.sim_time_s).q
            add_ghost(self._renderer.scene, self.sim.scenario, q_d)
            error = math.hypot(state.pose[0] - q_d[0], state.pose[1] - q_d[1])
            text = f"t = {state.sim_time_s:5.2f} s   position error {error:.3f} m   blue ghost = desired pose"
        else:
            goal = sim.scenario.goal
            assert goal is not None
            add_ghost(self._renderer.scene, self.sim.scenario, np.array(goal.pose))
            error = math.hypot(state.pose[0] - goal.pose[0], state.pose[1] - goal.pose[1])
            text = f"t = {state.sim_time_s:5.2f} s   {error:.3f} m to the goal   blue ghost = goal"
        frame = self._renderer.render()
        self._writer.append_data(draw_text(frame, text))
        self.frames += 1

    def close(self) -> None:
        self._writer.close()
        if self._renderer is not None:
            self._renderer.close()
        log.info("video: %d frames written to %s", self.frames, self.path)


def frame_team(
    camera: Any, model: Any, data: Any, robot_roots: list[int], config: VideoConfig, smooth: bool
) -> None:
    """Aim ``camera`` (a free MjvCamera) at the object and the robots' root bodies, backing off to keep them
    all in view; with ``smooth`` it moves only ``SMOOTHING`` of the way there."""
    import mujoco

    obj = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
    members = np.array([data.xpos[obj][:2], *(data.xpos[root][:2] for root in robot_roots)])
    centre = members.mean(axis=0)
    spread = float(np.max(np.linalg.norm(members - centre, axis=1)))
    distance = config.distance_m + FRAMING_PER_M * spread
    lookat = np.array([centre[0], centre[1], 0.2])
    if smooth:
        lookat = camera.lookat + SMOOTHING * (lookat - camera.lookat)
        distance = camera.distance + SMOOTHING * (distance - camera.distance)
    camera.lookat[:] = lookat
    camera.distance = distance


def add_ghost(scene: Any, scenario: Any, desired_pose: np.ndarray) -> None:
    """The object's main box at ``desired_pose`` (x, y, yaw of p), translucent, into an MjvScene."""
    import mujoco

    if scene.ngeom >= scene.maxgeom:
        return
    obj = scenario.object
    x, y, yaw = desired_pose
    rx, ry = obj.reference_point
    c, s = math.cos(yaw), math.sin(yaw)
    centre = np.array([x - (c * rx - s * ry), y - (s * rx + c * ry), obj.size[2] / 2])
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    mujoco.mjv_initGeom(
        scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_BOX, np.array(obj.size) / 2, centre, rot.flatten(),
        GHOST_RGBA,
    )  # fmt: skip
    scene.ngeom += 1


def draw_text(frame: np.ndarray, text: str) -> np.ndarray:
    """``frame`` (h, w, 3) uint8 with ``text`` in white on a dark band at the top (PIL, from matplotlib)."""
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    band = max(18, frame.shape[0] // 20)
    draw.rectangle((0, 0, frame.shape[1], band), fill=(20, 20, 20))
    draw.text((8, (band - 11) // 2), text, fill=(255, 255, 255))
    return np.asarray(image)


def open_video(sim: Simulation, path: Path, config: VideoConfig | None = None) -> Video | None:
    """A Video writing to ``path``, or None (logged with what to install) when rendering is not possible."""
    config = config or VideoConfig()
    try:
        import imageio.v2 as imageio
    except ImportError as exc:
        log.error("no video: %s; %s", exc, INSTALL_HINT)
        return None
    try:
        import mujoco

        probe = mujoco.Renderer(sim.model, 32, 32)
        probe.close()
    except Exception as exc:  # mujoco raises several kinds when no GL context can be made
        log.error("no video: MuJoCo cannot render offscreen (%s); %s", exc, INSTALL_HINT)
        return None
    try:
        writer = imageio.get_writer(path, fps=config.fps, codec="libx264", quality=7, macro_block_size=16)
    except Exception as exc:  # imageio raises several kinds when ffmpeg is missing
        log.error("no video: cannot open an mp4 writer (%s); %s", exc, INSTALL_HINT)
        return None
    return Video(sim, path, config, writer)
