"""What every robot kind gives its agent: its own MJCF and a behaviour that turns measurements into commands.

The agent process (``node.py``) is the same for every kind; it looks the kind up in ``KINDS`` (``kinds.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from protocol.errors import FieldError, check_finite
from protocol.messages import ObjectState, RobotAllocation, RobotState, SpawnReply, WorldInfo
from protocol.robot_kind import Kind


@dataclass(frozen=True, slots=True)
class Decision:
    """One control tick's output: the motor command (LowCmd-like) and what the agent reports."""

    mode: str
    """one of AgentStatus's modes: idle, approach, engage, push, fallen"""
    q: np.ndarray
    """(n,) joint position targets"""
    dq: np.ndarray
    """(n,) joint velocity targets"""
    kp: np.ndarray
    """(n,) position gains"""
    kd: np.ndarray
    """(n,) velocity gains"""
    tau: np.ndarray
    """(n,) feed-forward torques (N m) or forces (N)"""
    in_contact: bool
    contact_point: np.ndarray
    """(2,) world frame, m: the measured contact point (the plate's centre when not in contact)"""
    contact_normal: np.ndarray
    """(2,) world frame unit vector: the direction the robot pushes in"""
    force_limit_n: float
    """the largest push force the robot can give now, N (reported to the coordinator, which plans with it)"""
    fallen: bool = False
    push_force_n: float = 0.0
    """the plate's low-passed press along its normal, N: the force the robot gives the object"""


class Behaviour(Protocol):
    def update(
        self, state: RobotState, obj: ObjectState, allocation: RobotAllocation | None, dt_s: float
    ) -> Decision: ...


@dataclass(frozen=True, slots=True)
class KindFigures:
    """The figures of one robot kind that decide where it fits, what it can push and how well it tracks.

    ``width_m``: across its push direction, m, > 0: two robots on one face need this much between their
    contact points. ``push_limit_n``: the largest push force it offers the coordinator when it starts, N, > 0.
    ``standoff_m``: how far behind the face its base starts, m, > 0 (clear of the object, room to engage).
    ``length_m``: along its heading, m, > 0: twice the reach from its base to the push plate's front, so
    that a rectangle this long centred on its start covers the whole robot (the scenario checks' footprint).
    ``tracking_tolerance_m``: the largest final position error of a run that succeeds, m, > 0.
    """

    width_m: float
    push_limit_n: float
    standoff_m: float
    length_m: float
    tracking_tolerance_m: float

    def __post_init__(self) -> None:
        figures = ("width_m", "push_limit_n", "standoff_m", "length_m", "tracking_tolerance_m")
        check_finite(self, figures, positive=True)


@dataclass(frozen=True, slots=True)
class RobotKind:
    """A robot kind: how to describe it (MJCF text), how to build its behaviour once it is spawned, its
    figures (computed from its description and controller on first use: the A1's need its MuJoCo model), and
    the rate its controller decides at (its motors hold each command until the next, at the physics rate)."""

    name: Kind
    mjcf: Callable[[], str]
    behaviour: Callable[[WorldInfo, SpawnReply], Behaviour]
    figures: Callable[[], KindFigures]
    control_rate_hz: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.control_rate_hz) and self.control_rate_hz > 0):
            raise FieldError("control_rate_hz", f"must be a finite number > 0, got {self.control_rate_hz}")

    def control_every(self, control_period_s: float) -> int:
        """The world's control ticks between two decisions of this kind (at least 1)."""
        return max(1, round(1.0 / (self.control_rate_hz * control_period_s)))


def next_decision(step: int, every: int) -> int:
    """The tick after ``step`` a robot deciding every ``every`` ticks answers next: the next one of the ticks
    ``1 + k * every``. So robots of one kind answer the same ticks whenever each joined (a tick's states go
    out in one burst for all of them), and a robot at the coordinator's rate answers the tick right after
    each plan, which its allocation reaches at once."""
    return step + 1 + (-step) % every


def decides_at(step: int, first_step: int, every: int) -> bool:
    """Whether a robot whose first decision was at ``first_step`` decides at ``step``: its first tick, then
    the ticks ``next_decision`` names. For loops that step the world themselves (the in-process harnesses);
    an agent is told by its state's arrival."""
    return step == first_step or (step > first_step and (step - 1) % every == 0)
