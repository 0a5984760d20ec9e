"""The robot kinds a team may be made of, by the name ``--robot`` and a scenario's ``robot_kind`` take.

The facts of each kind (its description, behaviour and figures) are in ``robot_agent/kinds.py``.
"""

from __future__ import annotations

from enum import StrEnum


class Kind(StrEnum):
    """A robot kind."""

    PUSHER = "pusher"
    A1 = "a1"
