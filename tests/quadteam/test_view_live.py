"""``quadteam view`` watched by a Foxglove WebSocket client nobody here wrote, npm's
``@foxglove/ws-protocol`` run with node (``tests/foxglove_client``; ``.ci/run`` installs it with ``npm ci``),
during a pusher run."""

from __future__ import annotations

import base64
import json
import math
import re
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from quadteam.team.launcher import ProcessSpec, Team, free_tcp_port

from helpers.foxglove_decode import as_dict, decoder
from helpers.routed import team_logs, wait_for_log
from helpers.worlds import write_scenario

CLIENT = Path(__file__).parents[1] / "foxglove_client"
NAMESPACE = "qt_view"
FRAMES = 30
"""scene messages at least (a second of the view's 30 Hz); the client reads until the view stops"""

pytestmark = [
    pytest.mark.system,
    pytest.mark.skipif(shutil.which("node") is None, reason="needs node (see .ci/run)"),
]
pytest.importorskip("foxglove", reason="quadteam view needs the 'view' extra (foxglove-sdk)")


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.startswith("{")]


def test_a_foxglove_client_from_npm_receives_scenes_in_which_the_object_moves_and_a_robot_joins(
    team: Team, tmp_path: Path
) -> None:
    assert (CLIENT / "node_modules" / "@foxglove" / "ws-protocol").is_dir(), (
        f"the npm client is not installed: run `npm ci` in {CLIENT}"
    )
    scenario = write_scenario(tmp_path / "wire.toml", duration=3.0, late_join_at=1.0)  # r1, r2 from 1 s
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    flags = ("--namespace", NAMESPACE, "--connect", endpoint)
    router = team.start(ProcessSpec("router", "quadteam.router", ("--listen", endpoint)))
    wait_for_log(router, "listening on")
    view = team.start(ProcessSpec("view", "quadteam.view.live", (str(scenario), "--port", "0", *flags)))
    wait_for_log(view, "Foxglove WebSocket", timeout_s=60.0)
    port = re.search(r"ws://127\.0\.0\.1:(\d+)", view.log_path.read_text())
    assert port is not None, view.tail()
    # the client connects and subscribes before the run starts, so it sees the run from its first frame
    out = tmp_path / "client.jsonl"
    with out.open("w") as stream, (tmp_path / "client.err").open("w") as err:
        client = subprocess.Popen(
            ["node", str(CLIENT / "client.mjs"), f"ws://127.0.0.1:{port.group(1)}", str(FRAMES), "120",
             "/scene", "/plots/tracking"],
            stdout=stream, stderr=err,
        )  # fmt: skip
    try:
        deadline = time.monotonic() + 30.0
        while '"/scene"' not in out.read_text() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert '"/scene"' in out.read_text(), (tmp_path / "client.err").read_text()
        sim = (
            str(scenario),
            *flags,
            "--expect",
            "viewer",
            "--expect",
            "coordinator",
            "--startup-timeout",
            "60",
        )
        simulator = team.start(ProcessSpec("simulator", "simulator", sim))
        team.start(ProcessSpec("coordinator", "coordinator", (str(scenario), *flags)))
        for robot in ("r1", "r2"):
            team.start(
                ProcessSpec(
                    f"agent-{robot}",
                    "robot_agent",
                    ("--id", robot, "--robot", "pusher", "--scenario", str(scenario), *flags),
                )
            )
        assert team.wait(simulator, 120.0) == 0, team_logs(team)
        time.sleep(0.5)  # a few frames of the end state
        view.popen.send_signal(signal.SIGTERM)
        assert team.wait(view, 10.0) == 0, view.tail()
        assert client.wait(timeout=30) == 0, (tmp_path / "client.err").read_text()
        assert "frames sent" in view.tail(), view.tail()
    finally:
        if client.poll() is None:
            client.kill()
            client.wait()
    lines = _lines(out)
    (advertised,) = (
        line["advertise"] for line in lines if line.get("advertise", {}).get("topic") == "/scene"
    )
    assert (advertised["schemaName"], advertised["encoding"]) == ("foxglove.SceneUpdate", "protobuf")
    scene_class = decoder(advertised["schemaName"], base64.b64decode(advertised["schema"]))
    scenes = [
        as_dict(scene_class, base64.b64decode(line["data"]))
        for line in lines
        if line.get("topic") == "/scene"
    ]
    assert len(scenes) >= FRAMES
    ids = [{e["id"] for e in scene["entities"]} for scene in scenes]
    assert {"object", "robot/r1", "forces"} <= ids[-1]
    # r2 joins at 1 s of simulated time: absent from the first frames, present in the last
    assert "robot/r2" not in ids[0] and "robot/r2" in ids[-1]
    xs = [
        next(e for e in s["entities"] if e["id"] == "object")["cubes"][0]["pose"]["position"]["x"]
        for s in scenes
    ]
    # the object was pushed along +x while the client watched (r1 reaches it at 2.7 s)
    assert xs[-1] - xs[0] > 0.01, xs
    tracking = [
        json.loads(base64.b64decode(line["data"])) for line in lines if line.get("topic") == "/plots/tracking"
    ]
    assert tracking and all(math.isfinite(t["position_error_m"]) for t in tracking)
    assert tracking[-1]["sim_time_s"] == pytest.approx(3.0, abs=0.05)
