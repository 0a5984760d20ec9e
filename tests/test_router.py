"""``quadteam router``: a team whose processes connect only to the router runs a scenario end to end."""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from protocol.geometry import face
from protocol.messages import Allocation, RobotAllocation, WorldEvent
from protocol.session import SessionOptions
from quadteam.launcher import Launched, ProcessSpec, Team, free_tcp_port

from driver import Driver
from worlds import write_scenario

NAMESPACE = "qt_router"


def _push_r1(force_n: float) -> Allocation:
    f = face((-0.4, 0.4, -0.3, 0.3), "-x")
    robot = RobotAllocation(
        robot_id="r1", active=True, face="-x", force_n=force_n, direction_body=f.normal,
        contact_point_body=f.point(0.0), contact_offset_m=0.0,
    )  # fmt: skip
    return Allocation(step=0, sim_time_s=0.0, robots=(robot,))


@pytest.fixture
def team(tmp_path: Path) -> Iterator[Team]:
    team = Team(tmp_path / "logs")
    yield team
    team.stop(grace_s=3.0)
    assert all(p.popen.poll() is not None for p in team.processes)


def _start_router(team: Team) -> tuple[Launched, str]:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = team.start(ProcessSpec("router", "quadteam.router", ("--listen", endpoint)))
    return router, endpoint


def _wait_for_log(launched: Launched, text: str, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while text not in launched.log_path.read_text(errors="replace"):
        assert launched.popen.poll() is None, launched.tail()
        assert time.monotonic() < deadline, f"{text!r} not in the log:\n{launched.tail()}"
        time.sleep(0.05)


def _logs(team: Team) -> str:
    return "\n".join(f"--- {p.spec.name}\n{p.tail(20)}" for p in team.processes)


@pytest.mark.parametrize("mode", ["client", "peer"])
def test_team_connected_only_to_a_router_pushes_the_object(team: Team, tmp_path: Path, mode: str) -> None:
    router, endpoint = _start_router(team)
    _wait_for_log(router, "listening on")
    zenoh_flags = ("--mode", mode, "--connect", endpoint, "--namespace", NAMESPACE)
    scenario = write_scenario(tmp_path / "wire.toml", duration=3.0)
    sim_args = (str(scenario), *zenoh_flags, "--expect", "allocator", "--deadline", "5")
    simulator = team.start(ProcessSpec("simulator", "simulator", sim_args))
    agent_args = ("--id", "r1", "--start=-1.3,0,0", *zenoh_flags, "--wait-timeout", "30")
    agent = team.start(ProcessSpec("agent-r1", "robot_agent", agent_args))
    options = SessionOptions(mode=mode, connect=(endpoint,), namespace=NAMESPACE)
    driver = Driver(options, _push_r1(25.0))
    try:
        assert team.wait(simulator, 120.0) == 0, _logs(team)
        assert team.wait(agent, 10.0) == 0, _logs(team)
        assert driver.ended.wait(5.0)
    finally:
        driver.close()
    poses = driver.object_poses()
    assert len(poses) == 1500
    assert poses[-1][0] > 0.01  # the push went through the router
    joined = [e.subject for e in driver.of_type(WorldEvent) if e.kind == "robot_joined"]
    assert joined == ["r1"]
    assert driver.stats("simulator")["missed_deadlines"] == 0
    # the router saw them come and go, then stops at once on SIGTERM with exit code 0
    _wait_for_log(router, f"{mode} ")
    router.popen.send_signal(signal.SIGTERM)
    assert team.wait(router, 5.0) == 0, router.tail()
    assert "router closed" in router.tail()


def test_router_refuses_a_malformed_endpoint(team: Team) -> None:
    router = team.start(ProcessSpec("router", "quadteam.router", ("--listen", "127.0.0.1:7447")))
    assert team.wait(router, 10.0) == 2
    assert "endpoint must look like tcp/0.0.0.0:7447, got '127.0.0.1:7447'" in router.tail()
