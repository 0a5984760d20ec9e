"""What compose.yaml runs, without containers: a recorder process and agents that pick their own robot ids."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from protocol.scenario import load_scenario
from quadteam.team.launcher import ProcessSpec, Team, free_tcp_port
from robot_agent.claim import first_free

from helpers.worlds import write_scenario


@pytest.mark.system
def test_replicas_with_id_auto_take_distinct_robots_and_the_recorder_reports(
    team: Team, tmp_path: Path
) -> None:
    # robots r1, r2; long enough that the replica that lost a race finds the run still going (a second of
    # pushers takes a quarter of a second)
    scenario = write_scenario(tmp_path / "wire.toml", duration=8.0, late_join_at=0.0)
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    zenoh_flags = ("--namespace", "qt_roles", "--connect", endpoint)
    out = tmp_path / "results"
    sim_args = (str(scenario), "--namespace", "qt_roles", "--listen", endpoint, "--expect", "recorder")
    simulator = team.start(ProcessSpec("simulator", "simulator", (*sim_args, "--startup-timeout", "60")))
    recorder = team.start(
        ProcessSpec("record", "quadteam.recording.record", (str(scenario), "--out", str(out), *zenoh_flags))
    )
    # three identical replicas for two robots, started together so that they race for the same ids: the one
    # that finds both held joins as an extra robot, r3
    agents = [
        team.start(
            ProcessSpec(
                f"agent-{i}",
                "robot_agent",
                ("--id", "auto", "--robot", "pusher", "--scenario", str(scenario), *zenoh_flags),
            )
        )
        for i in range(3)
    ]
    logs = lambda: "\n".join(f"--- {p.spec.name}\n{p.tail(12)}" for p in team.processes)  # noqa: E731
    assert team.wait(simulator, 120.0) == 0, logs()
    assert team.wait(recorder, 15.0) == 0, logs()
    codes = [team.wait(a, 15.0) for a in agents]
    assert None not in codes, logs()  # every replica exits once the run is over
    assert codes == [0, 0, 0], logs()
    assert sum("joining as r3" in a.tail(40) for a in agents) == 1, logs()
    metrics = json.loads((out / "metrics.json").read_text())
    joined = {r["id"]: r["joined_at"] for r in metrics["robots"]}
    assert sorted(joined) == ["r1", "r2", "r3"]
    # the scenario's robots at the start; the extra one as soon as it has lost its races, while the run goes
    assert joined["r1"] == joined["r2"] == 0.0 and 0.0 <= joined["r3"] < 8.0
    assert metrics["sim_time_s"] == pytest.approx(8.0, abs=0.003)
    assert (out / "run.mcap").stat().st_size > 10_000
    assert load_scenario(out / "scenario.toml") == load_scenario(scenario)


def test_first_free_takes_scenario_order_and_skips_taken_ids(tmp_path: Path) -> None:
    scenario = load_scenario(write_scenario(tmp_path / "wire.toml", duration=3.0, late_join_at=2.0))
    assert first_free(scenario, set()).id == "r1"
    robot = first_free(scenario, {"r1", "r9"})
    assert (robot.id, robot.join_at_s, robot.start) == ("r2", 2.0, (-1.3, 1.5, 0.0))
    assert first_free(scenario, {"r1", "r2"}) is None


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--id", "auto"], "--id: 'auto' needs --scenario"),
        (["--id", "r1", "--scenario", "push_line", "--face=+x"], "--face: given with --scenario"),
        (["--id", "r7", "--scenario", "push_line"], "scenario 'push_line' has no robot 'r7' (has r1, r2)"),
    ],
)
@pytest.mark.system
def test_agent_refuses_inconsistent_id_flags(flags: list[str], message: str) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "robot_agent", *flags], capture_output=True, text=True, timeout=30
    )
    assert result.returncode == 2
    assert message in result.stderr
