"""protocol.working: a participant's word, while it computes, that it is still working on a tick."""

from __future__ import annotations

import time

import pytest

from protocol.codec import decode
from protocol.errors import FieldError
from protocol.messages import Working
from protocol.working import WorkingBeacon


class Recorded:
    """A publisher that keeps what is put."""

    def __init__(self) -> None:
        self.payloads: list[bytes] = []

    def put(self, payload: bytes) -> None:
        self.payloads.append(payload)

    def words(self) -> list[Working]:
        return [decode(p, Working) for p in self.payloads]


def test_a_long_computation_is_announced_with_its_step_until_it_ends() -> None:
    publisher = Recorded()
    beacon = WorkingBeacon(publisher, "coordinator", period_s=0.05)
    try:
        with beacon.on(700):
            started = time.monotonic()
            while len(publisher.payloads) < 3 and time.monotonic() - started < 10.0:
                time.sleep(0.01)
            assert time.monotonic() - started >= 3 * 0.05  # a period apart, the first a period in
        ended = len(publisher.payloads)
        time.sleep(0.3)
    finally:
        beacon.close()
    words = publisher.words()
    assert len(words) >= 3
    assert {(w.participant_id, w.step) for w in words} == {("coordinator", 700)}
    # one put may have been on its way as the block ended; none after
    assert len(publisher.payloads) - ended <= 1 and len(publisher.payloads) == beacon.put


def test_a_computation_shorter_than_the_period_puts_nothing() -> None:
    publisher = Recorded()
    beacon = WorkingBeacon(publisher, "coordinator", period_s=0.2)
    try:
        for step in range(20):
            with beacon.on(step):
                time.sleep(0.005)
        time.sleep(0.3)
    finally:
        beacon.close()
    assert publisher.payloads == []


def test_a_beacon_refuses_a_period_that_is_not_positive() -> None:
    with pytest.raises(FieldError, match="period_s"):
        WorkingBeacon(Recorded(), "coordinator", period_s=0.0)
