"""Exception types of the contract: every one names the field that is wrong."""

from __future__ import annotations

import math
from collections.abc import Iterable


class ProtocolError(ValueError):
    """Base class: something that crossed a process boundary is not valid."""


class FieldError(ProtocolError):
    """A value is invalid; ``field`` is its dotted path, e.g. ``robot_state.joint_q[2]``."""

    def __init__(self, field: str, problem: str) -> None:
        self.field = field
        self.problem = problem
        super().__init__(f"{field}: {problem}")


class DecodeError(FieldError):
    """A received payload could not be decoded into a valid message."""


class ScenarioError(FieldError):
    """A scenario file is invalid; ``field`` is the TOML path, e.g. ``object.mass``."""


def check_finite(owner: object, names: Iterable[str], positive: bool = False) -> None:
    """Raise FieldError naming the first of ``owner``'s attributes ``names`` that is not a finite number >= 0
    (> 0 with ``positive``): the check of every frozen set of gains, rules and figures."""
    for name in names:
        value = getattr(owner, name)
        if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
            raise FieldError(name, f"must be a finite number {'>' if positive else '>='} 0, got {value}")
