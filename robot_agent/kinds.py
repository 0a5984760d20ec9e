"""The registry of robot kinds: every fact about a kind (its MJCF, its behaviour, its figures), by kind."""

from __future__ import annotations

from protocol.errors import FieldError
from protocol.robot_kind import Kind
from robot_agent.a1.behaviour import A1
from robot_agent.behaviour import KindFigures, RobotKind
from robot_agent.pusher.behaviour import PUSHER

KINDS: dict[Kind, RobotKind] = {kind.name: kind for kind in (PUSHER, A1)}
KIND_NAMES: tuple[str, ...] = tuple(kind.value for kind in Kind)
"""the kinds' names, in the order of ``Kind``: the choices of every ``--robot`` flag"""


def mjcf_by_kind() -> dict[str, str]:
    """Every kind's MJCF text, by kind name: what a viewer needs to draw the robots of any team."""
    return {str(name): kind.mjcf() for name, kind in KINDS.items()}


def robot_kind(name: str) -> RobotKind:
    """The kind called ``name``; FieldError listing the valid names otherwise."""
    try:
        return KINDS[Kind(name)]
    except ValueError:
        raise FieldError("robot", f"unknown robot kind {name!r} (valid: {', '.join(KIND_NAMES)})") from None


def kind_figures(name: str) -> KindFigures:
    """The figures of the kind called ``name`` (see ``KindFigures``); FieldError for an unknown name."""
    return robot_kind(name).figures()
