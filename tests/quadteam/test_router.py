"""``quadteam router``: a team whose processes connect only to the router runs a scenario end to end."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

from protocol.messages import WorldEvent
from protocol.session import SessionOptions
from quadteam.team.launcher import Launched, ProcessSpec, Team, free_tcp_port

from helpers.routed import run_pusher_through, wait_for_log

pytestmark = pytest.mark.system

NAMESPACE = "qt_router"


def _start_router(team: Team) -> tuple[Launched, str]:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = team.start(ProcessSpec("router", "quadteam.router", ("--listen", endpoint)))
    return router, endpoint


@pytest.mark.parametrize("mode", ["client", "peer"])
def test_team_connected_only_to_a_router_pushes_the_object(team: Team, tmp_path: Path, mode: str) -> None:
    router, endpoint = _start_router(team)
    wait_for_log(router, "listening on")
    options = SessionOptions(mode=mode, connect=(endpoint,), namespace=NAMESPACE)
    driver = run_pusher_through(team, tmp_path, options, duration_s=3.0)
    poses = driver.object_poses()
    assert len(poses) == 1500
    assert poses[-1][0] > 0.01  # the push went through the router
    joined = [e.subject for e in driver.of_type(WorldEvent) if e.kind == "robot_joined"]
    assert joined == ["r1"]
    assert driver.stats("simulator")["missed_deadlines"] == 0
    # the router saw them come and go, then stops at once on SIGTERM with exit code 0
    wait_for_log(router, f"{mode} ")
    router.popen.send_signal(signal.SIGTERM)
    assert team.wait(router, 5.0) == 0, router.tail()
    assert "router closed" in router.tail()


def test_router_refuses_a_malformed_endpoint(team: Team) -> None:
    router = team.start(ProcessSpec("router", "quadteam.router", ("--listen", "127.0.0.1:7447")))
    assert team.wait(router, 10.0) == 2
    assert "endpoint must look like tcp/0.0.0.0:7447, got '127.0.0.1:7447'" in router.tail()
