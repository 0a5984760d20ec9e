"""Small scenarios built in code for the simulator's tests, and run logs written without a run."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mcap.writer import Writer

from protocol.codec import encode
from protocol.messages import WorldTick
from protocol.scenario import RobotSpec, Scenario, parse_scenario
from scenarios.box_world import box_world, write_world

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


def write_scenario(path: Path, duration: float, late_join_at: float | None = None) -> Path:
    """A 4 kg box on mu 0.3 with robot r1 behind its -x face (and r2 joining at ``late_join_at``); its path
    goes 0.25 m/s along x for up to 4 s, ending by ``duration`` (a path that outlasts the run is refused)."""
    end_s = min(4.0, duration)
    robots = [RobotSpec(id="r1", face="-x", offset_m=0.0, start=(-1.3, 0.0, 0.0), join_at_s=0.0)]
    if late_join_at is not None:
        robots.append(
            RobotSpec(id="r2", face="-x", offset_m=0.2, start=(-1.3, 1.5, 0.0), join_at_s=late_join_at)
        )
    world = box_world("wire", duration, robots, path_x_m=0.25 * end_s, path_times_s=(0.0, end_s))
    return write_world(world, path)


def write_log(path: Path, records: list[tuple[str, bytes]]) -> None:
    """A log as the recorder writes it: unchunked, one channel per key."""
    with path.open("wb") as stream:
        writer = Writer(stream, use_chunking=False)
        writer.start(profile="", library="quadteam")
        channels: dict[str, int] = {}
        for i, (key, payload) in enumerate(records):
            if key not in channels:
                channels[key] = writer.register_channel(topic=key, message_encoding="msgpack", schema_id=0)
            writer.add_message(channels[key], log_time=i, data=payload, publish_time=i, sequence=i)
        writer.finish()


def every_tick_put(ticks: Sequence[WorldTick]) -> bool:
    """Whether ``ticks`` are every tick the simulator put from the start, in order: the first names none
    before it, each other the one before it (``WorldTick.previous_step``)."""
    return [t.previous_step for t in ticks] == [-1, *(t.step for t in ticks[:-1])]


def ticks(n: int) -> list[tuple[str, bytes]]:
    """(key, payload) of ``n`` world ticks from step 0, for ``write_log``."""
    made = [WorldTick(step=i, previous_step=i - 1, sim_time_s=0.002 * i, allocation_step=-1, robots=(),
                      reporting=()) for i in range(n)]  # fmt: skip
    return [("qt/world/tick", encode(t)) for t in made]
