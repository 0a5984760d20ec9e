"""Waiting on a run for as long as it moves: a test fails on a run that stalls, never on one that a busy
machine only slows down.

A test that waited a fixed number of wall seconds for a run failed whenever the machine was busy enough to
stretch the run past it. The run's own progress is its simulator's ticks, which it publishes in lockstep and
in real time alike: a wait ends in failure only once no tick has come for ``STALL_S``.
"""

from __future__ import annotations

import time
from types import TracebackType

import zenoh

from protocol.keys import Keys
from protocol.session import SessionOptions, open_session
from protocol.timeouts import INPUT_TIMEOUT_S, MAX_MISSES, STARTUP_GRACE_S, TICK_DEADLINE_S
from quadteam.team.launcher import Launched

STALL_S = 1.5 * max(STARTUP_GRACE_S, MAX_MISSES * TICK_DEADLINE_S, INPUT_TIMEOUT_S)
"""how long a run may go without a tick before a test calls it stalled, s of wall time: longer than any wait
of the team's own (the start-up's grace, a participant's missed deadlines before it is dropped, an input's
timeout), so a run that waits one of them out is not called stalled"""


class RunProgress:
    """When the team's simulator last put a tick, as a test process sees it (a context manager: its Zenoh
    session is closed on exit).

    Open it once every process of the test is started: nothing may fork a process that holds a session.
    """

    def __init__(self, options: SessionOptions, stall_s: float = STALL_S) -> None:
        self.stall_s = stall_s
        self.ticks = 0
        self._last_s = time.monotonic()  # the start-up counts from the watch's start
        self._session = open_session(options)
        self._sub = self._session.declare_subscriber(Keys(options.namespace).tick, self._on_tick)

    def _on_tick(self, _sample: zenoh.Sample) -> None:
        self.ticks += 1
        self._last_s = time.monotonic()

    def stalled(self) -> bool:
        """Whether no tick has come for ``stall_s``."""
        return time.monotonic() - self._last_s > self.stall_s

    def wait(self, launched: Launched) -> int | None:
        """``launched``'s exit code once it exits; None if the run stalls first. A process that outlives the
        run (its ticks stopped) has ``stall_s`` from the last tick to exit."""
        while (code := launched.popen.poll()) is None:
            if self.stalled():
                return None
            time.sleep(0.05)
        return code

    def close(self) -> None:
        self._sub.undeclare()
        self._session.close()

    def __enter__(self) -> RunProgress:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        self.close()
