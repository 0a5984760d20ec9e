"""When the simulator may start, or go on past a scheduled join: every expected participant is ready or gone.

Pure: no clocks of its own, no Zenoh. Each expected participant (the scenario's robots due by now, and what
the simulator ``--expect``s) is in one of four states, from its liveliness token and what it has sent:

- ready: a robot that has asked to be spawned, a node or observer whose token is there;
- waiting: its token is there but it has not asked yet (an agent still loading): waited for, however long,
  since it is alive and on its way;
- gone: its token appeared, then vanished (the process died or stopped): never waited for;
- absent: no token ever seen. Waited for only for a grace period counted from the last time the start-up
  moved on (someone appeared, asked or went), so that a slow start-up that keeps moving is never cut short,
  and one that nobody else will join does not hang.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass

from protocol.errors import FieldError


@dataclass(frozen=True, slots=True)
class Roll:
    """Who of the expected participants is in which state (each id in exactly one), and whether to go on."""

    ready: tuple[str, ...]
    waiting: tuple[str, ...]
    gone: tuple[str, ...]
    absent: tuple[str, ...]
    go: bool
    """nobody alive is still on its way, and every absent one has had its grace"""


class StartupWait:
    """The start-up's roll call, and the time it last moved on (``grace_s`` after which absent ones are
    left out)."""

    def __init__(self, grace_s: float, now_s: float) -> None:
        if grace_s < 0:
            raise FieldError("startup_grace_s", f"must be >= 0, got {grace_s}")
        self.grace_s = grace_s
        self._moved_s = now_s
        self._last: tuple[frozenset[str], ...] | None = None

    def roll(
        self,
        expected: Sequence[str],
        ready: Collection[str],
        alive: Collection[str],
        gone: Collection[str],
        now_s: float,
    ) -> Roll:
        """The roll of ``expected`` at ``now_s``: ``ready`` (asked, or present), ``alive`` (token there now),
        ``gone`` (token seen, then vanished)."""
        states: dict[str, list[str]] = {"ready": [], "waiting": [], "gone": [], "absent": []}
        for participant in expected:
            if participant in ready and participant in alive:
                states["ready"].append(participant)
            elif participant in alive:
                states["waiting"].append(participant)
            elif participant in gone:
                states["gone"].append(participant)
            else:
                states["absent"].append(participant)
        seen = tuple(frozenset(v) for v in states.values())
        if seen != self._last:
            self._last, self._moved_s = seen, now_s
        patient = bool(states["absent"]) and now_s - self._moved_s < self.grace_s
        return Roll(
            ready=tuple(states["ready"]),
            waiting=tuple(states["waiting"]),
            gone=tuple(states["gone"]),
            absent=tuple(states["absent"]),
            go=not states["waiting"] and not patient,
        )

    def quiet_s(self, now_s: float) -> float:
        """Wall seconds since the start-up last moved on."""
        return now_s - self._moved_s
