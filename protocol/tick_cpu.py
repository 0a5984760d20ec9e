"""The CPU time a process spends per control tick it handles, its start-up left out.

Every thread counts (``time.process_time``): the loop's, the callbacks', and Zenoh's own, which send and
receive the messages. It is what a team of processes costs the machine's cores, which on a small machine
bound a lockstep run more than any one process's latency (docs/performance.md). Each process reports it in
its ``ProcessStats`` as ``cpu_ms_per_tick``.
"""

from __future__ import annotations

import time
from collections.abc import Callable

STAT_NAME = "cpu_ms_per_tick"


class TickCpu:
    """Counts the ticks a process handles and its CPU time since the first."""

    def __init__(self, process_time: Callable[[], float] = time.process_time) -> None:
        self._process_time = process_time
        self._start_s: float | None = None
        self._ticks = 0

    def tick(self) -> None:
        """One more tick handled (the first only starts the count: the start-up is before it)."""
        if self._start_s is None:
            self._start_s = self._process_time()
        else:
            self._ticks += 1

    def ms_per_tick(self) -> float | None:
        """The CPU time per tick since the first, ms; None before a second tick."""
        if self._start_s is None or self._ticks == 0:
            return None
        return 1e3 * (self._process_time() - self._start_s) / self._ticks

    def add_to(self, values: dict[str, float]) -> None:
        """Put ``cpu_ms_per_tick`` into a ProcessStats' values, once it is known."""
        if (ms := self.ms_per_tick()) is not None:
            values[STAT_NAME] = ms
