"""Commands over the wire: an observer that records everything can neither forge nor replay a command, and
no log holds the key.

A real simulator process on loopback; the test process is robot r1's agent (so that it knows the key the
spawn reply gave it), the real recorder, and an attacker that subscribes to r1's commands and sends, at a few
ticks, a captured command again (a replay), a captured command with its payload changed under its old MAC,
and a command whose MAC it computed under a key of its own.
"""

from __future__ import annotations

import dataclasses
import threading
from pathlib import Path

import pytest
import zenoh

from protocol.codec import decode, encode
from protocol.command_mac import CommandKey
from protocol.messages import (
    Message,
    ProcessStats,
    RobotCommand,
    RobotState,
    SpawnReply,
    SpawnRequest,
    WorldEvent,
    WorldTick,
)
from protocol.session import open_session, reliable_publisher, wait_for_world
from quadteam.recording.export import export_log
from quadteam.recording.recorder import Recorder, read_records
from robot_agent.pusher.description import pusher_mjcf

from helpers.driver import TeamRun
from helpers.progress import RunProgress
from helpers.worlds import write_scenario

pytestmark = pytest.mark.system

START = (-1.3, 0.0, 0.0)
ZEROS = (0.0, 0.0, 0.0)
PUSH = (40.0, 40.0, 15.0)
"""what the attacker's commands ask: the pusher's full force, so any accepted one would move it"""
ATTACK_EVERY = 50


def test_an_observer_of_every_command_can_neither_forge_nor_replay_one_and_no_log_holds_the_key(
    tmp_path: Path,
) -> None:
    team = TeamRun(tmp_path)
    ended = threading.Event()
    sessions: list[zenoh.Session] = []
    try:
        team.simulator(write_scenario(tmp_path / "auth.toml", duration=1.0), "--expect", "recorder")
        options = team.session_options()
        keys = options.keys
        observer, agent = open_session(options), open_session(options)
        sessions += [observer, agent]

        def on_message(_key: str, message: Message) -> None:
            if isinstance(message, WorldEvent) and message.kind == "run_end":
                ended.set()

        recorder = Recorder(observer, keys, tmp_path / "run.mcap", on_message)
        held = [observer.liveliness().declare_token(keys.observer_alive("recorder"))]  # dropped: undeclared

        captured: dict[int, RobotCommand] = {}
        attacks: list[int] = []
        intruder = reliable_publisher(observer, keys.robot_command("r1"))
        wrong_key = CommandKey.generate()

        def capture(sample: zenoh.Sample) -> None:
            command = decode(sample.payload.to_bytes(), RobotCommand)
            captured.setdefault(command.step, command)

        def attack(sample: zenoh.Sample) -> None:
            step = decode(sample.payload.to_bytes(), WorldTick).step
            if step % ATTACK_EVERY != ATTACK_EVERY // 2 or step - 5 not in captured:
                return
            seen = captured[step - 5]
            intruder.put(encode(seen))  # replayed as it was
            changed = dataclasses.replace(seen, step=step, next_step=step + 1, tau=PUSH)
            intruder.put(encode(changed))  # old MAC, new payload
            forged = wrong_key.sign("r1", step, step + 1, ZEROS, ZEROS, ZEROS, ZEROS, PUSH)
            intruder.put(encode(forged))  # its own key
            attacks.append(step)

        held += [observer.declare_subscriber(keys.robot_command("r1"), capture)]
        held += [observer.declare_subscriber(keys.tick, attack)]
        held += [agent.liveliness().declare_token(keys.robot_alive("r1"))]
        assert wait_for_world(agent, keys, 30.0, lambda: False) is not None, team.logs()
        request = SpawnRequest(
            robot_id="r1", kind="pusher", mjcf=pusher_mjcf(), initial_pose=START, at_step=0
        )
        replies = [r.ok for r in agent.get(keys.spawn, payload=encode(request), timeout=30.0) if r.ok]
        reply = decode(replies[0].payload.to_bytes(), SpawnReply)
        assert reply.accepted, reply.reason
        key = CommandKey.from_hex(reply.command_key)
        commands = reliable_publisher(agent, keys.robot_command("r1"))

        def answer(sample: zenoh.Sample) -> None:
            tick = decode(sample.payload.to_bytes(), WorldTick)
            commands.put(encode(key.sign("r1", tick.step, tick.step + 1, ZEROS, ZEROS, ZEROS, ZEROS, ZEROS)))

        held += [agent.declare_subscriber(keys.tick, answer)]
        with RunProgress(options) as progress:
            while not ended.wait(0.1):
                assert not progress.stalled(), team.logs()
        assert team.wait_all() == {"simulator": 0}, team.logs()
        recorder.close()
    finally:
        for session in sessions:
            session.close()
        team.stop()

    records = list(read_records(tmp_path / "run.mcap"))
    messages = [(r.key, r.message()) for r in records]
    recorded_commands = [m for k, m in messages if k == keys.robot_command("r1")]
    assert len(recorded_commands) >= 500  # the observer saw every command, the attacks' too
    stats = [m for _, m in messages if isinstance(m, ProcessStats) and m.participant_id == "simulator"]
    counters = stats[-1].as_dict()
    assert len(attacks) == 10
    assert counters["rejected_messages"] == 3 * len(attacks)
    assert counters["replayed_commands"] == len(attacks)
    states = [m for _, m in messages if isinstance(m, RobotState) and m.robot_id == "r1"]
    assert max(abs(s.joint_q[0] - START[0]) + abs(s.joint_q[1]) for s in states) < 1e-3  # never pushed

    export_log(tmp_path / "run.mcap", tmp_path / "run.json.mcap")
    logs = [tmp_path / "run.mcap", tmp_path / "run.json.mcap", *sorted((tmp_path / "logs").iterdir())]
    # named, not shown: a failing assertion must not print the key either
    secrets = (key.secret, key.hex().encode())
    leaked = [log.name for log in logs if any(s in log.read_bytes() for s in secrets)]
    assert leaked == []
