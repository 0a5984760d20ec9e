"""Robots joining and leaving a running team over Zenoh: a late agent process is spawned and gets force, a
killed one leaves at once, and the object keeps tracking."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import pytest

from protocol.messages import ObjectState, WorldTick
from protocol.scenario import load_scenario
from protocol.session import open_session
from quadteam.recording.recorder import Recorder, read_records
from quadteam.report.metrics import compute_metrics
from quadteam.team.launcher import ProcessSpec

from helpers.detection import record_detection
from helpers.driver import TeamRun
from helpers.worlds import every_tick_put, write_scenario

pytestmark = pytest.mark.system


def test_robot_added_mid_run_and_one_killed_the_run_completes_and_tracks(tmp_path: Path) -> None:
    team = TeamRun(tmp_path)
    path = write_scenario(tmp_path / "team.toml", duration=10.0, late_join_at=0.0)
    # the object starts moving once the first robots have had time to engage (about 3 s)
    path.write_text(path.read_text().replace("times = [0.0, 4.0]", "times = [3.0, 9.0]"))
    try:
        team.simulator(path, "--expect", "coordinator", "--expect", "recorder", "--deadline", "30")
        coordinator_args = (str(path), "--connect", team.endpoint, "--namespace", team.namespace)
        team.team.start(ProcessSpec("coordinator", "coordinator", coordinator_args))
        team.agent("r1", "--start=-1.3,0,0")
        victim = team.agent("r2", "--start=-1.3,1.5,0", "--offset=0.2")
        # the third agent's process itself starts mid-run: a shell waits, then execs it (started before this
        # test opens its Zenoh session, so nothing forks a process that holds one)
        late = (f"{sys.executable} -m robot_agent --id r3 --robot pusher --offset=-0.2 --start=-1.3,-1.5,0 "
                f"--connect {team.endpoint} --namespace {team.namespace}")  # fmt: skip
        log = (tmp_path / "logs" / "agent-r3.log").open("wb")
        # once the run has started (however loaded the machine): its start-up takes it a few simulated seconds
        # in
        sim_log = tmp_path / "logs" / "simulator.log"
        wait = f"until grep -qs ' started ' {sim_log}; do sleep 0.1; done"
        third = subprocess.Popen(["sh", "-c", f"{wait}; exec {late}"], stdout=log, stderr=subprocess.STDOUT,
                                 start_new_session=True)  # fmt: skip
        session = open_session(team.session_options())
        killed = threading.Event()

        def on_message(_key: str, message) -> None:
            if isinstance(message, WorldTick) and message.sim_time_s >= 6.0 and not killed.is_set():
                killed.set()
                victim.popen.kill()

        recorder = Recorder(session, team.session_options().keys, tmp_path / "run.mcap", on_message)
        token = session.liveliness().declare_token(team.session_options().keys.observer_alive("recorder"))
        try:
            codes = team.wait_all()
            assert codes.pop("agent-r2") == -9 and set(codes.values()) == {0}, team.logs()
            third.wait(timeout=30)
        finally:
            token.undeclare()
            recorder.close()
            session.close()
    finally:
        team.stop()
        if third.poll() is None:
            third.kill()
        third.wait()
        log.close()
    metrics = compute_metrics(load_scenario(path), read_records(tmp_path / "run.mcap"))
    robots = {r.id: r for r in metrics.robots}
    assert third.returncode == 0
    assert set(robots) == {"r1", "r2", "r3"}
    assert robots["r1"].joined_at == 0.0 and robots["r1"].left_at is None
    assert robots["r3"].joined_at is not None and robots["r3"].joined_at > 0.0  # spawned mid-run
    assert robots["r2"].left_at is not None
    record_detection("killed agent's robot left after the kill", robots["r2"].left_at - 6.0, "s simulated")
    assert 6.0 <= robots["r2"].left_at < 6.1  # within 100 ms of the kill
    record_detection("the late robot spawned at", robots["r3"].joined_at, "s simulated")
    record_detection("final position error", metrics.final_position_error_m, "m")
    # the box comes to rest about 0.10 m short (static friction holds it once the path has stopped and the
    # law's residual push is below breakaway); a team that stopped pushing at the kill, halfway along the
    # 1 m path, would end 0.5 m off
    assert metrics.final_position_error_m < 0.15
    messages = [r.message() for r in read_records(tmp_path / "run.mcap")]
    ticks = [m for m in messages if isinstance(m, WorldTick)]
    assert every_tick_put(ticks)
    assert sum(isinstance(m, ObjectState) for m in messages) == len(ticks) and ticks[-1].step >= 5000 - 5
