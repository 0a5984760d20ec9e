"""A lockstep participant's word that it is still computing its answer to a tick.

A computation that can outlast the simulator's tick deadline (the coordinator planning a new way to the goal
through the obstacles: seconds on a loaded machine) runs inside ``WorkingBeacon.on(step)``. While it runs, a
thread puts a ``Working`` for that step every ``WORKING_PERIOD_S``, and the simulator waits for the answer
(``simulator.barrier.TickDeadline``) rather than count a miss, drop the participant after three and step
without it, which would make the run's numbers depend on the machine's load. A process that is hung or
stopped runs no thread either, so it still misses its deadline. Entering ``on`` costs two assignments: the
thread is started once, and a computation shorter than the period puts nothing.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from protocol.codec import encode
from protocol.errors import FieldError
from protocol.messages import Working
from protocol.timeouts import WORKING_PERIOD_S


class WorkingBeacon:
    """Puts ``Working(participant_id, step)`` on ``publisher`` every ``period_s`` while ``on(step)`` is
    entered; ``close`` stops its thread (before the session closes)."""

    def __init__(self, publisher: Any, participant_id: str, period_s: float = WORKING_PERIOD_S) -> None:
        if not period_s > 0:
            raise FieldError("period_s", f"must be > 0, got {period_s}")
        self._publisher = publisher
        self._participant_id = participant_id
        self._period_s = period_s
        self._step: int | None = None
        self._since_s = 0.0
        """when the computation started, or the beacon last put (monotonic)"""
        self._closed = threading.Event()
        self.put = 0
        """how many it has put"""
        self._thread = threading.Thread(target=self._run, name="working-beacon", daemon=True)
        self._thread.start()

    @contextmanager
    def on(self, step: int) -> Iterator[None]:
        """Say that the answer to ``step`` is being computed, for as long as the block runs."""
        self._since_s = time.monotonic()
        self._step = step
        try:
            yield
        finally:
            self._step = None

    def _run(self) -> None:
        # polled at a quarter of the period: a first word at most 1.25 periods into the computation
        while not self._closed.wait(self._period_s / 4):
            step = self._step
            if step is None or time.monotonic() - self._since_s < self._period_s:
                continue
            self._since_s = time.monotonic()
            self._publisher.put(encode(Working(participant_id=self._participant_id, step=step)))
            self.put += 1

    def close(self) -> None:
        self._closed.set()
        self._thread.join()
