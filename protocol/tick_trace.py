"""Where a lockstep tick's wall time goes: the moments of its phases in every process, on request.

With ``QUADTEAM_TICK_TRACE=DIR`` in its environment, a process notes (CLOCK_MONOTONIC in ns, phase, step) at
each ``mark`` and appends the notes to ``DIR/<pid>.txt`` every ``FLUSH_EVERY`` marks and at exit. The clock
is the machine's, shared by its processes, so the phases of one step line up across them
(``quadteam.bench.tick_trace`` reads them). Without the variable ``mark`` returns at once.
"""

from __future__ import annotations

import atexit
import os
import time
from enum import StrEnum
from pathlib import Path

ENV = "QUADTEAM_TICK_TRACE"
FLUSH_EVERY = 4096


class Phase(StrEnum):
    """A moment of a control tick, in the order a lockstep tick passes them."""

    PUBLISH = "sim_publish"
    """the simulator starts building the tick's states"""
    PUBLISHED = "sim_published"
    """the simulator has put the states and the tick"""
    AGENT_TICK = "agent_tick"
    """an agent's loop has the tick"""
    AGENT_INPUTS = "agent_inputs"
    """it has the tick's states and the allocation the tick names"""
    AGENT_DECIDED = "agent_decided"
    """its behaviour has decided the command"""
    AGENT_SENT = "agent_sent"
    """it has put its command and its status"""
    PLANNED = "coordinator_planned"
    """the coordinator has planned the tick (a planning tick only)"""
    ANSWERED = "coordinator_answered"
    """the coordinator has put its allocation and its barrier answer"""
    COMMAND = "sim_command"
    """the simulator's loop has a robot's command"""
    STEP = "sim_step"
    """every answer is in: the simulator steps the physics"""


class _Trace:
    def __init__(self, folder: str | None) -> None:
        self.path = Path(folder) / f"{os.getpid()}.txt" if folder else None
        self.notes: list[tuple[int, str, int]] = []
        if self.path is not None:
            atexit.register(self.flush)

    def flush(self) -> None:
        if self.path is None or not self.notes:
            return
        notes, self.notes = self.notes, []
        with self.path.open("a") as stream:
            stream.writelines(f"{t} {phase} {step}\n" for t, phase, step in notes)


_TRACE = _Trace(os.environ.get(ENV))


def mark(phase: Phase, step: int) -> None:
    """Note that this process reached ``phase`` of control tick ``step`` (nothing unless tracing is on)."""
    if _TRACE.path is None:
        return
    _TRACE.notes.append((time.monotonic_ns(), phase.value, step))
    if len(_TRACE.notes) >= FLUSH_EVERY:
        _TRACE.flush()
