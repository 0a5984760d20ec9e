"""protocol.loop_channel: a LoopChannel over a real session on loopback (order, rings, wake-ups, bad samples),
and the Alarm that bounds a loop's waits."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterator

import pytest

from protocol.codec import encode
from protocol.loop_channel import Alarm, on_own_robot_key
from protocol.messages import AgentStatus, ObjectState, WorldTick
from protocol.participant import Participant
from protocol.session import SessionOptions, reliable_publisher
from quadteam.team.launcher import free_tcp_port

from helpers.messages_examples import EXAMPLES

NAMESPACE = "qt_loop_channel"


@pytest.fixture
def participant() -> Iterator[Participant]:
    options = SessionOptions(listen=(f"tcp/127.0.0.1:{free_tcp_port()}",), namespace=NAMESPACE)
    node = Participant("tester", options, logging.getLogger("test"), ("rejected_messages",))
    yield node
    node.close()


def _tick(step: int) -> bytes:
    return encode(WorldTick(step=step, previous_step=step - 1, sim_time_s=0.002 * step, allocation_step=-1,
                            robots=(), reporting=()))  # fmt: skip


def _object(step: int) -> bytes:
    zero = (0.0, 0.0, 0.0)
    return encode(ObjectState(step=step, sim_time_s=0.002 * step, pose=zero, velocity=zero))


def test_what_was_put_before_a_tick_is_in_its_ring_once_the_tick_is_read(participant: Participant) -> None:
    """The guarantee the agent's loop relies on: reading the tick, then its states, is not a race."""
    keys = participant.keys
    ticks = participant.loop_channel(keys.tick, WorldTick, 64)
    objects = participant.loop_channel(keys.object_state, ObjectState, 8)
    pub_tick = reliable_publisher(participant.session, keys.tick)
    pub_object = reliable_publisher(participant.session, keys.object_state)
    for step in range(200):
        pub_object.put(_object(step))
        pub_tick.put(_tick(step))
        (tick,) = ticks.wait()
        assert tick.step == step
        assert [o.step for o in objects.poll()] == [step]


def test_a_full_ring_keeps_the_newest_samples_in_order(participant: Participant) -> None:
    ticks = participant.loop_channel(participant.keys.tick, WorldTick, 4)
    publisher = reliable_publisher(participant.session, participant.keys.tick)
    for step in range(10):
        publisher.put(_tick(step))
    deadline = time.monotonic() + 5
    seen: list[int] = []
    while time.monotonic() < deadline and (not seen or seen[-1] != 9):
        seen += [t.step for t in ticks.poll()]
    assert seen == [6, 7, 8, 9]


def test_wake_ends_a_wait_with_nothing_and_a_timeout_bounds_one(participant: Participant) -> None:
    ticks = participant.loop_channel(participant.keys.tick, WorldTick, 4)
    threading.Timer(0.2, ticks.wake).start()
    assert ticks.wait() == []
    start = time.monotonic()
    assert ticks.wait(0.3) == []
    assert time.monotonic() - start >= 0.25
    assert ticks.poll() == []
    assert participant.counters["rejected_messages"] == 0  # a wake-up is not a bad message


def test_a_bad_sample_is_counted_and_skipped_and_the_good_ones_around_it_are_read(
    participant: Participant,
) -> None:
    ticks = participant.loop_channel(participant.keys.tick, WorldTick, 8)
    publisher = reliable_publisher(participant.session, participant.keys.tick)
    publisher.put(_tick(1))
    publisher.put(b"\x93not a tick")
    publisher.put(_object(2))  # a valid message of the wrong kind for this key
    publisher.put(_tick(3))
    got: list[int] = []
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and got[-1:] != [3]:
        got += [t.step for t in ticks.wait()]
    assert got == [1, 3]
    assert participant.counters["rejected_messages"] == 2


def test_an_alarm_rings_once_at_its_moment_and_a_later_moment_set_before_then_moves_it() -> None:
    rang: list[float] = []
    alarm = Alarm(lambda: rang.append(time.monotonic()))
    try:
        start = time.monotonic()
        alarm.set(start + 0.1)
        alarm.set(start + 0.3)  # moved on before it came: it rings at the later one only
        time.sleep(0.6)
        assert len(rang) == 1 and rang[0] - start >= 0.29
        alarm.set(time.monotonic() + 0.05)  # after it rang: set again, it rings again
        time.sleep(0.3)
        assert len(rang) == 2
    finally:
        alarm.close()


def test_a_closed_alarm_never_rings() -> None:
    rang: list[float] = []
    alarm = Alarm(lambda: rang.append(time.monotonic()))
    alarm.set(time.monotonic() + 0.2)
    alarm.close()
    time.sleep(0.4)
    assert rang == []


def test_a_robot_message_on_another_robots_key_is_refused_and_counted(participant: Participant) -> None:
    keys = participant.keys
    statuses = participant.loop_channel(keys.agent_statuses, AgentStatus, 8, on_own_robot_key(keys, "status"))
    status = EXAMPLES["agent_status"]
    assert isinstance(status, AgentStatus)
    reliable_publisher(participant.session, keys.agent_status("r9")).put(encode(status))  # r1's, on r9's key
    reliable_publisher(participant.session, keys.agent_status(status.robot_id)).put(encode(status))
    got: list[AgentStatus] = []
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and not got:
        got += statuses.wait(1.0)
    assert [s.robot_id for s in got] == [status.robot_id]
    assert participant.counters["rejected_messages"] == 1
