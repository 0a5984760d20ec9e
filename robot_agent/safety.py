"""When an agent may act on the team's allocation, and when it must go safe instead.

A robot must never keep pushing on forces the coordinator decided long ago: if the coordinator dies or hangs,
its last allocation is stale. The gate decides, tick by tick, from what the tick itself says:
- the tick's ``allocation_step`` names the allocation the team acts on; it is stale when it is older than
  ``max_age_s`` of simulated time (the coordinator plans every few ticks, so a fresh one is a few ticks old);
- when a lockstep participant's liveliness token vanishes (the coordinator was killed), every allocation
  stamped up to then is void at once; a restarted coordinator's allocations are stamped later, so they count.

Going safe means acting as if the robot had no allocation: the behaviour's ``idle`` mode, which holds where it
stands with zero push force.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass

from protocol.errors import FieldError

log = logging.getLogger("robot_agent")


@dataclass(frozen=True, slots=True)
class SafetyConfig:
    """How old an allocation may be before the agent stops acting on it."""

    max_allocation_age_s: float = 0.1

    def __post_init__(self) -> None:
        if not 0.0 < self.max_allocation_age_s <= 10.0:
            raise FieldError("max_allocation_age_s", f"must be in (0, 10] s, got {self.max_allocation_age_s}")


class AllocationGate:
    """Tells the agent's loop whether the allocation a tick names may be acted on; thread-safe."""

    def __init__(self, config: SafetyConfig, control_period_s: float) -> None:
        self.max_age_steps = round(config.max_allocation_age_s / control_period_s)
        self.control_period_s = control_period_s
        self.safe_ticks = 0
        """ticks on which the agent went safe because its allocation was stale or void"""
        self._lock = threading.Lock()
        self._void_through = -1
        self._newest_seen = -1
        self._safe_reason: str | None = None

    def seen(self, allocation_step: int) -> None:
        """An allocation stamped ``allocation_step`` arrived (any thread)."""
        with self._lock:
            self._newest_seen = max(self._newest_seen, allocation_step)

    def participant_left(self, participant: str) -> None:
        """A lockstep participant's token vanished (any thread): void every allocation it may have made."""
        with self._lock:
            self._void_through = self._newest_seen
        log.warning(
            "%s's liveliness token vanished: allocations up to step %d are void",
            participant,
            self._void_through,
        )

    def usable(self, tick_step: int, allocation_step: int) -> bool:
        """True when the allocation stamped ``allocation_step`` may be acted on at tick ``tick_step``.

        ``allocation_step`` < 0 means there is none yet: not usable, and not a fault either.
        """
        if allocation_step < 0:
            return False
        with self._lock:
            void = allocation_step <= self._void_through
        age = tick_step - allocation_step
        if void:
            reason = f"its author left (allocation of step {allocation_step})"
        elif age > self.max_age_steps:
            age_s = age * self.control_period_s
            reason = f"it is stale ({age_s:.3f} s old, allocation of step {allocation_step})"
        else:
            if self._safe_reason is not None:
                log.info(
                    "step %d: fresh allocation (step %d): acting on it again", tick_step, allocation_step
                )
                self._safe_reason = None
            return True
        self.safe_ticks += 1
        if self._safe_reason is None:
            log.warning("step %d: holding a safe stance, not acting on the allocation: %s", tick_step, reason)
            self._safe_reason = reason
        return False
