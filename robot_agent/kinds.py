"""The registry of robot kinds an agent can be (``--robot``)."""

from __future__ import annotations

from protocol.errors import FieldError
from robot_agent.a1.behaviour import A1
from robot_agent.behaviour import RobotKind
from robot_agent.pusher.behaviour import PUSHER

KINDS: dict[str, RobotKind] = {kind.name: kind for kind in (PUSHER, A1)}


def mjcf_by_kind() -> dict[str, str]:
    """Every kind's MJCF text, by kind name: what a viewer needs to draw the robots of any team."""
    return {name: kind.mjcf() for name, kind in KINDS.items()}


def robot_kind(name: str) -> RobotKind:
    """The kind called ``name``; FieldError listing the valid names otherwise."""
    if name not in KINDS:
        raise FieldError("robot", f"unknown robot kind {name!r} (available: {sorted(KINDS)})")
    return KINDS[name]
