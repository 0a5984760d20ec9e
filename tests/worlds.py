"""Small scenarios built in code for the simulator's tests."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from protocol.scenario import Scenario, parse_scenario

BASE: dict[str, Any] = {
    "name": "test",
    "duration": 5.0,
    "seed": 0,
    "object": {
        "shape": "box",
        "size": [0.8, 0.6, 0.4],
        "mass": 5.0,
        "com_offset": [0.0, 0.0],
        "reference_point": [0.0, 0.0],
        "initial_pose": [0.0, 0.0, 0.0],
    },
    "terrain": [{"friction": 0.4, "region": [-20.0, 20.0, -20.0, 20.0]}],
    "trajectory": {"kind": "line", "points": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], "times": [0.0, 4.0]},
    "robot": [{"id": "r1", "face": "-x", "offset": 0.0, "start": [-1.2, 0.0, 0.0], "join_at": 0.0}],
}


def scenario(**changes: Any) -> Scenario:
    """BASE with top-level tables replaced or updated: ``scenario(object={"mass": 9.0})``."""
    data = copy.deepcopy(BASE)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key].update(value)
        else:
            data[key] = value
    return parse_scenario(data)


SCENARIO = """
name = "wire"
duration = {duration}
seed = 0
[object]
shape = "box"
size = [0.8, 0.6, 0.4]
mass = 4.0
com_offset = [0.0, 0.0]
reference_point = [0.0, 0.0]
initial_pose = [0.0, 0.0, 0.0]
[[terrain]]
friction = 0.3
region = [-20.0, 20.0, -20.0, 20.0]
[trajectory]
kind = "line"
points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
times = [0.0, 4.0]
[[robot]]
id = "r1"
face = "-x"
offset = 0.0
start = [-1.3, 0.0, 0.0]
join_at = 0.0
"""

LATE_ROBOT = """
[[robot]]
id = "r2"
face = "-x"
offset = 0.2
start = [-1.3, 1.5, 0.0]
join_at = {join_at}
"""


def write_scenario(path: Path, duration: float, late_join_at: float | None = None) -> Path:
    """A 4 kg box on mu 0.3 with robot r1 behind its -x face (and r2 joining at ``late_join_at``)."""
    text = SCENARIO.format(duration=duration)
    if late_join_at is not None:
        text += LATE_ROBOT.format(join_at=late_join_at)
    path.write_text(text)
    return path
