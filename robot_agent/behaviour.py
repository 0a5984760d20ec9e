"""What every robot kind gives its agent: its own MJCF and a behaviour that turns measurements into commands.

The agent process (``node.py``) is the same for every kind; it looks the kind up in ``KINDS`` (``kinds.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from protocol.messages import ObjectState, RobotAllocation, RobotState, SpawnReply, WorldInfo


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
class RobotKind:
    """A robot kind: how to describe it (MJCF text) and how to build its behaviour once it is spawned."""

    name: str
    mjcf: Callable[[], str]
    behaviour: Callable[[WorldInfo, SpawnReply], Behaviour]
    width_m: float
    """across its push direction, m: robots side by side on a face need this much room"""
