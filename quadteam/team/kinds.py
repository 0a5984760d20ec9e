"""What the launcher, the scenario generator and the feasibility checks know of each robot kind.

One table, so a robot's width and push limit are not repeated wherever a scenario is checked or drawn. The
pusher's figures are read from its own description and controller; the A1's are the targets its controller is
being brought to (its width is the body's, legs in).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from protocol.errors import FieldError
from robot_agent.a1.behaviour import A1
from robot_agent.pusher.behaviour import PUSHER
from robot_agent.pusher.control import PusherGains
from robot_agent.pusher.description import DEFAULT_PARAMS


class Kind(StrEnum):
    """A robot kind, by the name ``--robots`` takes."""

    PUSHER = "pusher"
    A1 = "a1"


@dataclass(frozen=True, slots=True)
class KindSpec:
    """The figures of one robot kind that decide where it fits and what it can push.

    ``width_m``: across its push direction, m, > 0: two robots on one face need this much between their
    contact points. ``push_limit_n``: the largest push force it offers the coordinator, N, > 0.
    ``standoff_m``: how far behind the face its base starts, m, > 0 (clear of the object, room to engage).
    ``length_m``: along its heading, m, > 0: twice the reach from its base to the push plate's front, so
    that a rectangle this long centred on its start covers the whole robot (the scenario checks' footprint).
    """

    width_m: float
    push_limit_n: float
    standoff_m: float
    length_m: float

    def __post_init__(self) -> None:
        for name in ("width_m", "push_limit_n", "standoff_m", "length_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise FieldError(name, f"must be a finite number > 0, got {value}")


KIND_SPECS: dict[Kind, KindSpec] = {
    # PusherController.push_limit_n: its drive's limit less the margin it keeps
    Kind.PUSHER: KindSpec(
        width_m=PUSHER.width_m,
        push_limit_n=PusherGains().push_share * DEFAULT_PARAMS.force_limit_n,
        standoff_m=0.45,
        length_m=2 * DEFAULT_PARAMS.plate_reach_m,
    ),
    # the A1: its plate reaches 0.30 m ahead of the trunk centre (A1Params.plate_reach_m), beyond its feet
    Kind.A1: KindSpec(width_m=A1.width_m, push_limit_n=40.0, standoff_m=0.9, length_m=0.60),
}


def kind_spec(name: str) -> KindSpec:
    """The figures of the kind called ``name``; ValueError listing the valid names otherwise."""
    try:
        return KIND_SPECS[Kind(name)]
    except ValueError:
        raise FieldError("robots", f"unknown robot kind {name!r} (valid: {', '.join(Kind)})") from None
