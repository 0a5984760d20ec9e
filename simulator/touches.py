"""Touches that should not happen, the judge's count of bumps (pure): a robot's body, not its push plate,
touching the object, and anything touching an obstacle.

A robot walking round the object to another face, or approaching it, should not touch it; one pushing may
brush it with a leg. Neither the object nor a robot should touch an obstacle. The simulator, which alone
sees every contact, reports the start of each touch as a world event (``EventKind.ROBOT_TOUCHED``,
``EventKind.OBSTACLE_TOUCHED``), and the run's metrics say what the robot was doing then. A body in contact
for many ticks, or one that chatters on and off, is one touch: its next touch counts only once it has been
clear for ``clear_steps`` control ticks.
"""

from __future__ import annotations

from collections.abc import Iterable

from protocol.obstacles import Obstacle

OBJECT_SUBJECT = "object"
"""the ``obstacle_touched`` event's subject when the object (or a load on it) touched the obstacle"""
CLEAR_S = 0.2
"""how long a robot must stay clear of the object before its next touch counts as another, s"""
_SAYS = "its {} touched the object"


def touch_detail(part: str) -> str:
    """The ``robot_touched`` event's detail for ``part``, the geom that touched as the simulator names it."""
    return _SAYS.format(part)


def touched_part(detail: str) -> str:
    """The part a ``robot_touched`` event's detail names (:func:`touch_detail` read back)."""
    head, tail = _SAYS.split("{}")
    return detail.removeprefix(head).removesuffix(tail)


def obstacle_detail(index: int, obstacle: Obstacle) -> str:
    """The ``obstacle_touched`` event's detail: which obstacle of the scenario (``index``, 0 first)."""
    return f"obstacle {index} ({obstacle.describe()})"


def touched_obstacle(detail: str) -> int:
    """The obstacle's index an ``obstacle_touched`` event's detail names (:func:`obstacle_detail` read
    back)."""
    return int(detail.split()[1])


class TouchWatch:
    """What begins to touch (the robots' bodies the object, or anything an obstacle), tick by tick."""

    def __init__(self, clear_steps: int) -> None:
        if clear_steps < 1:
            raise ValueError(f"clear_steps: must be >= 1, got {clear_steps}")
        self.clear_steps = clear_steps
        self._last: dict[str, int] = {}
        """each robot's last step in contact"""

    def update(self, step: int, touching: Iterable[str]) -> list[str]:
        """Those (sorted) whose touch starts at ``step``, given those touching now."""
        started = []
        for robot in sorted(set(touching)):
            last = self._last.get(robot)
            if last is None or step - last > self.clear_steps:
                started.append(robot)
            self._last[robot] = step
        return started

    def forget(self, robot: str) -> None:
        """``robot`` has left the world: a robot of that id joining later starts clear."""
        self._last.pop(robot, None)
