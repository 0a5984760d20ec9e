"""Phase-based gait scheduler: which feet are in stance now and over the MPC horizon.

A gait is a period T, a per-leg phase offset (fraction of T) and a duty factor: leg i is in stance while its
phase ``phi_i = frac(t / T + offset_i)`` is below ``duty``, and swings for the rest of the period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from protocol.errors import FieldError


class GaitState(NamedTuple):
    """Every leg's place in the gait at one moment (legs FR, FL, RR, RL), from one phase computation; the
    times and progress as four Python floats each (what their users read leg by leg)."""

    stance: np.ndarray
    """(4,) bool: in stance"""
    age_s: tuple[float, float, float, float]
    """time since touchdown, s (0 in swing)"""
    left_s: tuple[float, float, float, float]
    """time to lift-off, s (0 in swing; infinite for a gait of duty 1)"""
    progress: tuple[float, float, float, float]
    """how far through its swing, in [0, 1] (0 in stance)"""


@dataclass(frozen=True, slots=True)
class Gait:
    """A periodic gait over the legs FR, FL, RR, RL."""

    name: str
    period_s: float
    offsets: tuple[float, float, float, float]
    """phase offset of each leg, fraction of the period in [0, 1)"""
    duty: float
    """fraction of the period each leg is in stance, (0, 1]"""

    def __post_init__(self) -> None:
        if not self.period_s > 0:
            raise FieldError("period_s", f"must be > 0, got {self.period_s}")
        if len(self.offsets) != 4 or not all(0.0 <= o < 1.0 for o in self.offsets):
            raise FieldError("offsets", f"must be 4 numbers in [0, 1), got {self.offsets}")
        if not 0.0 < self.duty <= 1.0:
            raise FieldError("duty", f"must be in (0, 1], got {self.duty}")

    @property
    def stance_s(self) -> float:
        return self.duty * self.period_s

    @property
    def swing_s(self) -> float:
        return (1.0 - self.duty) * self.period_s

    def phases(self, t_s: float | np.ndarray) -> np.ndarray:
        """phi_i(t) in [0, 1) for each leg; t_s scalar or (k,) gives (4,) or (k, 4)."""
        t = np.asarray(t_s, float)[..., None]
        return np.mod(t / self.period_s + np.asarray(self.offsets), 1.0)

    def contact(self, t_s: float | np.ndarray) -> np.ndarray:
        """Stance flags of the legs at t_s: (4,) bool, or (k, 4) for a (k,) array of times."""
        if self.duty >= 1.0:
            return np.ones((*np.shape(t_s), 4), bool)
        return self.phases(t_s) < self.duty

    def horizon(self, t_s: float, dt_s: float, n_steps: int) -> np.ndarray:
        """The contact table over the MPC horizon: stance flags at t_s + k dt_s, k = 0..n_steps-1. (N, 4)"""
        return self.contact(t_s + dt_s * np.arange(n_steps))

    def stance_times(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Each leg's time since touchdown and to lift-off, s: two (4,) arrays, both 0 for a swinging leg.

        A gait of duty 1 never lifts a foot: its age is t_s (the time since the gait started), its time to
        lift-off infinite.
        """
        if self.duty >= 1.0:
            return np.full(4, float(t_s)), np.full(4, np.inf)
        phi = self.phases(t_s)
        stance = phi < self.duty
        return np.where(stance, phi * self.period_s, 0.0), np.where(
            stance, (self.duty - phi) * self.period_s, 0.0
        )

    def state(self, t_s: float) -> GaitState:
        """``contact``, ``stance_times`` and ``swing_progress`` at t_s together, the same numbers.

        phi_i = frac(t / T + offset_i) in plain floats: four legs are cheaper in Python than in numpy calls.
        """
        if self.duty >= 1.0:
            return GaitState(np.ones(4, bool), (float(t_s),) * 4, (math.inf,) * 4, (0.0,) * 4)
        cycles, period, duty = t_s / self.period_s, self.period_s, self.duty
        phases = [(cycles + offset) % 1.0 for offset in self.offsets]
        stance = [phi < duty for phi in phases]
        legs = list(zip(phases, stance, strict=True))
        return GaitState(
            np.array(stance),
            tuple(phi * period if down else 0.0 for phi, down in legs),
            tuple((duty - phi) * period if down else 0.0 for phi, down in legs),
            tuple(0.0 if down else (phi - duty) / (1.0 - duty) for phi, down in legs),
        )

    def swing_progress(self, t_s: float) -> np.ndarray:
        """How far each leg is through its swing, in [0, 1] (0 for legs in stance). (4,)"""
        if self.duty >= 1.0:
            return np.zeros(4)
        phi = self.phases(t_s)
        return np.where(phi < self.duty, 0.0, (phi - self.duty) / (1.0 - self.duty))


TROT = Gait("trot", period_s=0.4, offsets=(0.0, 0.5, 0.5, 0.0), duty=0.6)
STAND = Gait("stand", period_s=0.4, offsets=(0.0, 0.0, 0.0, 0.0), duty=1.0)
