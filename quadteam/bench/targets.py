"""The project's speed targets, read off a ``quadteam bench`` run's figures (bench.json), each met or not.

A target names one figure by its path in bench.json and a bound. ``format_targets`` writes them as a table,
with the figures of an earlier run beside them when one is given (``quadteam bench --before OLD/bench.json``),
so that a change is judged on two runs made one after the other.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from protocol.errors import FieldError


@dataclass(frozen=True, slots=True)
class Target:
    """One bound on one figure of bench.json."""

    label: str
    path: tuple[str, ...]
    """keys into bench.json, outermost first"""
    bound: float
    at_least: bool
    """True: the figure must be >= bound (a speed); False: <= bound (a time)"""
    per: float = 1.0
    """the figure is divided by this first (a team's agents' CPU, per robot)"""

    def __post_init__(self) -> None:
        if not self.path:
            raise FieldError("target.path", "needs at least one key")
        if not self.per > 0:
            raise FieldError("target.per", f"must be > 0, got {self.per}")

    def figure(self, figures: Mapping[str, Any]) -> float:
        """The figure in ``figures`` (nan when that run did not measure it)."""
        value: Any = figures
        for key in self.path:
            if not isinstance(value, Mapping) or key not in value:
                return math.nan
            value = value[key]
        return float(value) / self.per if isinstance(value, int | float) else math.nan

    def met(self, figure: float) -> bool:
        if math.isnan(figure):
            return False
        return figure >= self.bound if self.at_least else figure <= self.bound

    @property
    def goal(self) -> str:
        return f"{'>=' if self.at_least else '<='} {self.bound:g}"


TARGETS = (
    Target("real-time factor, 1 A1 (lockstep, over Zenoh)", ("real_time_factor", "a1_1"), 2.0, True),
    Target("real-time factor, 3 A1s", ("real_time_factor", "a1_3"), 1.0, True),
    Target("real-time factor, 6 A1s", ("real_time_factor", "a1_6"), 0.5, True),
    Target("real-time factor, 12 pushers", ("real_time_factor", "pusher_12"), 0.6, True),
    Target("in-process real-time factor, 3 A1s", ("inprocess_real_time_factor", "a1_3"), 1.5, True),
    Target(
        "A1 agent's own work per 2 ms tick, mean ms",
        ("agent_work_per_tick_ms",),
        0.35,
        False,
    ),
    Target(
        "A1 agent's whole CPU per tick in a team of 3, ms",
        ("cpu_ms_per_tick", "a1_3", "agents"),
        0.6,
        False,
        per=3.0,
    ),
)


def format_targets(figures: Mapping[str, Any], before: Mapping[str, Any] | None = None) -> str:
    """The targets as a markdown table: the goal, the figure (and the earlier run's), met or not."""
    head = "| target | goal | " + ("before | " if before is not None else "") + "now | met |"
    lines = [head, "|---|---|" + ("---|" if before is not None else "") + "---|---|"]
    for target in TARGETS:
        now = target.figure(figures)
        cells = [target.label, target.goal]
        if before is not None:
            cells.append(_number(target.figure(before)))
        cells += [_number(now), "yes" if target.met(now) else "no"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _number(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{value:.3g}" if abs(value) < 10 else f"{value:.1f}"
