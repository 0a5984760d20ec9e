"""Test-side helpers for teams that reach each other only through a ``quadteam router``."""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path

from protocol.geometry import face
from protocol.messages import Allocation, RobotAllocation
from protocol.session import SessionOptions
from quadteam.team.launcher import Launched, ProcessSpec, Team

from helpers.driver import Driver
from helpers.worlds import write_scenario


def push_r1(force_n: float) -> Allocation:
    """r1 pushes the test box's -x face at its middle with ``force_n``."""
    f = face((-0.4, 0.4, -0.3, 0.3), "-x")
    robot = RobotAllocation(
        robot_id="r1", active=True, face="-x", force_n=force_n, direction_body=f.normal,
        contact_point_body=f.point(0.0), contact_offset_m=0.0,
    )  # fmt: skip
    return Allocation(step=0, sim_time_s=0.0, robots=(robot,))


def wait_for_log(launched: Launched, text: str, timeout_s: float = 10.0) -> None:
    """Until ``text`` is in ``launched``'s log; fails if it exits or the time runs out."""
    deadline = time.monotonic() + timeout_s
    while text not in launched.log_path.read_text(errors="replace"):
        assert launched.popen.poll() is None, launched.tail()
        assert time.monotonic() < deadline, f"{text!r} not in the log:\n{launched.tail()}"
        time.sleep(0.05)


def team_logs(team: Team) -> str:
    return "\n".join(f"--- {p.spec.name}\n{p.tail(20)}" for p in team.processes)


def run_pusher_through(
    team: Team,
    tmp_path: Path,
    options: SessionOptions,
    duration_s: float,
    env: Mapping[str, str] | None = None,
    agent_env: Mapping[str, str] | None = None,
) -> Driver:
    """A simulator and pusher r1, flagged with ``options``' endpoint, run ``duration_s`` while a driver
    pushes r1 with 25 N; returns the closed driver with what it saw. ``env`` is the processes' environment,
    ``agent_env`` the agent's when it differs."""
    flags = ("--mode", options.mode, "--connect", *options.connect, "--namespace", options.namespace)
    scenario = write_scenario(tmp_path / "wire.toml", duration=duration_s)
    sim_args = (str(scenario), *flags, "--expect", "allocator", "--deadline", "5")
    simulator = team.start(ProcessSpec("simulator", "simulator", sim_args), env)
    agent_args = ("--id", "r1", "--robot", "pusher", "--start=-1.3,0,0", *flags, "--wait-timeout", "30")
    agent = team.start(ProcessSpec("agent-r1", "robot_agent", agent_args), agent_env or env)
    driver = Driver(options, push_r1(25.0))
    try:
        assert team.wait(simulator, 120.0) == 0, team_logs(team)
        assert team.wait(agent, 10.0) == 0, team_logs(team)
        assert driver.ended.wait(5.0)
    finally:
        driver.close()
    return driver
