"""Exception types of the contract: every one names the field that is wrong."""

from __future__ import annotations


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
