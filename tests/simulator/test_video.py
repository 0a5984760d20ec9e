"""The simulator's video: frames rendered offscreen with EGL, and the text band drawn on them."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from simulator.video import draw_text

RENDER = """
import sys
from pathlib import Path
from protocol.scenario import load_scenario
from simulator.simulation import Simulation
from simulator.video import open_video
from scenarios import builtin_path
sim = Simulation(load_scenario(builtin_path("qp_vs_heuristic")))
video = open_video(sim, Path(sys.argv[1]))
if video is None:
    sys.exit(3)
for _ in range(100):
    sim.advance()
    video.on_tick(sim)
video.close()
"""


def test_draw_text_writes_white_text_on_a_dark_band() -> None:
    frame = np.full((480, 640, 3), 128, dtype=np.uint8)
    out = draw_text(frame, "t = 1.00 s")
    band = out[:24]
    assert band.max() > 200 and np.median(band) < 40  # light text on a dark band
    assert (out[30:] == 128).all()  # the picture below is untouched


@pytest.mark.system
def test_a_video_of_a_simulation_has_frames_at_the_frame_rate(tmp_path: Path) -> None:
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    path = tmp_path / "video.mp4"
    env = {**os.environ, "MUJOCO_GL": "egl"}
    done = subprocess.run(
        [sys.executable, "-c", RENDER, str(path)], env=env, capture_output=True, timeout=120
    )
    if done.returncode == 3:
        pytest.skip(f"no offscreen rendering here: {done.stderr.decode()[-300:]}")
    assert done.returncode == 0, done.stderr.decode()
    frames = imageio_ffmpeg.read_frames(str(path))
    meta = next(frames)
    assert tuple(meta["size"]) == (1280, 720)
    pictures = [np.frombuffer(f, dtype=np.uint8).reshape(720, 1280, 3) for f in frames]
    assert len(pictures) == 5  # 100 ticks of 2 ms at 25 frames per second
    assert pictures[-1][40:].std() > 5  # a rendered scene, not a blank picture
    rows = pictures[-1][40:].mean(axis=(1, 2))
    assert rows.min() > 25, rows.min()  # the whole frame is rendered: no black band below the picture
