"""An input read by a process's own loop, with no callback thread: a Zenoh ring of its newest samples.

Zenoh's receiving thread fills the ring as the link delivers, in order. So once a loop has read a tick from
its ring, whatever the simulator put before that tick is already in the other rings, and reading them is
not a race between threads. A callback would hand each sample to a Python thread of its own and then to
the loop: two thread switches, about 0.06 ms of the round trip and 0.05 ms of CPU per sample
(docs/performance.md). When a ring is full its oldest sample goes: a loop that fell behind wants
the newest ones.

A loop blocked in ``wait`` is woken by ``wake`` (any thread): an empty sample put on the key for this session
alone. A rare wait is bounded by ``wait(timeout_s)``'s own timer; a loop that waits with a deadline every tick
sets an ``Alarm`` instead, one thread for the whole run.
A loop checks its own flags (stop, run over) before each wait: a wake-up read along with messages is not
kept.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Any, Generic

import zenoh

from protocol.codec import M, decode
from protocol.errors import DecodeError
from protocol.keys import Keys

WAKE = b""
"""the payload of a wake-up: no message encodes to it"""

Check = Callable[[str, M], str | None]
"""a check of a decoded message against the key it came on: the reason to refuse it, or None"""


def on_own_robot_key(keys: Keys, what: str) -> Check[Any]:
    """The check that a message's ``robot_id`` is the robot its key names (``what`` names it in the reason):
    a robot's messages come on its own keys only."""

    def check(key: str, message: Any) -> str | None:
        if message.robot_id != keys.participant_of(key):
            return f"{what} of {message.robot_id!r} on another robot's key"
        return None

    return check


class LoopChannel(Generic[M]):
    """The ``kind`` messages on ``key``: the newest ``capacity`` samples, decoded when the loop reads them.

    A sample that does not decode, or that ``check`` refuses, is counted in ``counters["rejected_messages"]``
    and logged as one line naming the key.
    """

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        kind: type[M],
        capacity: int,
        counters: Counter[str],
        log: logging.Logger,
        check: Check[M] | None = None,
    ) -> None:
        self._session = session
        self._key = key
        self._kind = kind
        self._counters = counters
        self._log = log
        self._check = check
        self.subscriber = session.declare_subscriber(key, zenoh.handlers.RingChannel(capacity))
        """undeclared by its owner's close"""

    def _decoded(self, sample: zenoh.Sample, into: list[M]) -> None:
        payload = sample.payload.to_bytes()
        if payload == WAKE:
            return
        try:
            message = decode(payload, self._kind)
        except DecodeError as exc:
            self._refuse(sample, str(exc))
            return
        if self._check is not None and (reason := self._check(str(sample.key_expr), message)) is not None:
            self._refuse(sample, reason)
            return
        into.append(message)

    def _refuse(self, sample: zenoh.Sample, reason: str) -> None:
        self._counters["rejected_messages"] += 1
        self._log.warning("rejected message on %s: %s", sample.key_expr, reason)

    def poll(self) -> list[M]:
        """Every valid message in the ring now, oldest first; no wait."""
        messages: list[M] = []
        while (sample := self.subscriber.try_recv()) is not None:
            self._decoded(sample, messages)
        return messages

    def wait(self, timeout_s: float | None = None) -> list[M]:
        """Wait for a sample (at most ``timeout_s``), then every valid message in the ring, oldest first
        (empty: woken up, or timed out)."""
        timer = None if timeout_s is None else self._wake_after(timeout_s)
        try:
            sample = self.subscriber.recv()
        finally:
            if timer is not None:
                timer.cancel()
        messages: list[M] = []
        self._decoded(sample, messages)
        messages.extend(self.poll())
        return messages

    def wake(self) -> None:
        """End a ``wait`` of the loop (any thread)."""
        self._session.put(self._key, WAKE, allowed_destination=zenoh.Locality.SESSION_LOCAL)

    def _wake_after(self, delay_s: float) -> threading.Timer:
        timer = threading.Timer(delay_s, self.wake)
        timer.daemon = True
        timer.start()
        return timer


class Alarm:
    """Calls ``ring`` once the moment set last (``time.monotonic``) has come: the deadline of a loop's waits.

    One thread for the whole run. A loop that sets a later moment each tick (its deadline moves on before it
    is reached) costs no thread switch: the thread sleeps until the moment it knew, sees the later one and
    sleeps on. Only an earlier moment than the one it sleeps for, or one after it rang, wakes it at once.
    """

    def __init__(self, ring: Callable[[], None]) -> None:
        self._ring = ring
        self._at = math.inf
        self._closed = False
        self._cond = threading.Condition()
        self._thread = threading.Thread(target=self._run, name="alarm", daemon=True)
        self._thread.start()

    def set(self, at: float) -> None:
        with self._cond:
            sooner = at < self._at
            self._at = at
            if sooner:
                self._cond.notify()

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify()
        self._thread.join()

    def _run(self) -> None:
        with self._cond:
            while not self._closed:
                now = time.monotonic()
                if now < self._at:
                    self._cond.wait(None if self._at == math.inf else self._at - now)
                    continue
                self._at = math.inf
                self._cond.release()
                try:
                    self._ring()
                finally:
                    self._cond.acquire()
