"""A debounced contact flag on the push plate's force, for every robot kind.

The raw press (> a threshold) chatters: while an A1 trots against an object its plate force dips to or
under 2 N in about half the push ticks (measured in an in-process adaptive_drop), and a pusher's press sits
just over its 1 N threshold with a 1.5 N preload. Taken raw, each dip is a contact loss: the planner
withdraws the force, the robot backs off, and the gap of millimetres outlasts the loss timer. So the flag is
taken on the low-passed press with hysteresis:

    p_f <- p_f + min(1, dt / tau) (p - p_f)                     (first-order low-pass, time constant tau)
    on   when p_f > on_n;
    off  when p_f < off_n (< on_n) has held for off_after_s;    between the two the flag keeps its value.
"""

from __future__ import annotations

from dataclasses import dataclass

from protocol.errors import FieldError


@dataclass(frozen=True, slots=True)
class ContactDebounce:
    """Thresholds of the debounced contact flag (forces N, times s)."""

    on_n: float
    """the filtered press above which the plate touches"""
    off_n: float
    """the filtered press below which, held for ``off_after_s``, it no longer does"""
    off_after_s: float
    filter_s: float
    """time constant tau of the low-pass filter on the press"""

    def __post_init__(self) -> None:
        if not 0 <= self.off_n < self.on_n:
            raise FieldError("off_n", f"must be in [0, on_n={self.on_n}), got {self.off_n}")
        if not self.off_after_s >= 0:
            raise FieldError("off_after_s", f"must be >= 0, got {self.off_after_s}")
        if not self.filter_s > 0:
            raise FieldError("filter_s", f"must be > 0, got {self.filter_s}")


class ContactState:
    """The filtered press and the debounced flag; ``update`` once per control tick."""

    def __init__(self, params: ContactDebounce) -> None:
        self.params = params
        self.press_n = 0.0
        """the low-passed press, N"""
        self.in_contact = False
        self._low_s = 0.0

    def update(self, press_n: float, dt_s: float) -> bool:
        """Feed the raw press (N, >= 0: the object pushing the plate back) and return the debounced flag."""
        p = self.params
        self.press_n += min(1.0, dt_s / p.filter_s) * (press_n - self.press_n)
        if self.press_n > p.on_n:
            self.in_contact, self._low_s = True, 0.0
        elif self.press_n < p.off_n:
            self._low_s += dt_s
            if self._low_s >= p.off_after_s:
                self.in_contact = False
        else:
            self._low_s = 0.0
        return self.in_contact
