"""The A1 agent as a real process over Zenoh: it spawns its own MJCF, and pushes when allocated a force."""

from __future__ import annotations

from pathlib import Path

import pytest
import zenoh

from protocol.codec import decode
from protocol.geometry import face
from protocol.messages import AgentStatus, Allocation, RobotAllocation

from helpers.driver import Driver, TeamRun
from helpers.worlds import write_scenario

pytestmark = pytest.mark.system


def test_an_a1_agent_walks_up_to_the_box_and_pushes_it_over_the_wire(tmp_path: Path) -> None:
    team = TeamRun(tmp_path)
    f = face((-0.4, 0.4, -0.3, 0.3), "-x")
    push = Allocation(step=0, sim_time_s=0.0, robots=(RobotAllocation(
        robot_id="r1", active=True, face="-x", force_n=15.0, direction_body=f.normal,
        contact_point_body=f.point(0.0), contact_offset_m=0.0,
    ),))  # fmt: skip
    try:
        team.simulator(write_scenario(tmp_path / "wire.toml", duration=6.0), "--expect", "allocator")
        team.agent("r1", "--robot=a1", "--start=-1.3,0,0")
        driver = Driver(team.session_options(), push)
        statuses: list[AgentStatus] = []

        def on_status(sample: zenoh.Sample) -> None:
            statuses.append(decode(sample.payload.to_bytes(), AgentStatus))

        status_sub = driver.session.declare_subscriber(driver.keys.agent_status("r1"), on_status)
        try:
            codes = team.wait_all()
            assert set(codes.values()) == {0}, team.logs()
            assert driver.ended.wait(5.0)
        finally:
            status_sub.undeclare()
            driver.close()
    finally:
        team.stop()
    modes = [s.mode for s in statuses]
    assert modes[0] == "idle" and modes[-1] == "push"
    assert not any(s.fallen for s in statuses)
    final = driver.object_poses()[-1]
    assert final[0] > 0.05  # 15 N against 11.8 N of friction, pushed for the last seconds
    assert abs(final[1]) < 0.05
