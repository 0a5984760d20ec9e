"""The CPU time a process spends per control tick of the run, its start-up left out.

Every thread counts (``time.process_time``): the loop's, the callbacks', and Zenoh's own, which send and
receive the messages. It is what a team of processes costs the machine's cores, which on a small machine
bound a lockstep run more than any one process's latency (docs/performance.md). Each process reports it in
its ``ProcessStats`` as ``cpu_ms_per_tick``. It is counted per control tick of simulated time, whichever ticks
the process handles: the coordinator, which handles one tick in five, costs what it spends over all five.
"""

from __future__ import annotations

import time
from collections.abc import Callable

STAT_NAME = "cpu_ms_per_tick"


class TickCpu:
    """The control ticks since the first a process handled, and its CPU time since then."""

    def __init__(self, process_time: Callable[[], float] = time.process_time) -> None:
        self._process_time = process_time
        self._start_s: float | None = None
        self._first_step = 0
        self._ticks = 0

    def tick(self, step: int) -> None:
        """The process handles tick ``step`` (the first only starts the count: the start-up is before it)."""
        if self._start_s is None:
            self._start_s, self._first_step = self._process_time(), step
        else:
            self._ticks = max(self._ticks, step - self._first_step)

    def ms_per_tick(self) -> float | None:
        """The CPU time per tick since the first, ms; None before a second tick."""
        if self._start_s is None or self._ticks == 0:
            return None
        return 1e3 * (self._process_time() - self._start_s) / self._ticks

    def add_to(self, values: dict[str, float]) -> None:
        """Put ``cpu_ms_per_tick`` into a ProcessStats' values, once it is known."""
        if (ms := self.ms_per_tick()) is not None:
            values[STAT_NAME] = ms
