"""The A1's belief of the friction its feet can use, learnt from its own stance feet (never from the world).

The agent knows only its RobotState and messages, so the ground's friction coefficient is an estimate mu_b:
- it starts at a conservative ``mu_default``;
- it rises when the feet hold a traction ratio r = ||f_xy|| / f_z without slipping: held for about
  ``hold_s`` (r_h, a low-pass of the largest r among the tested stance feet), r_h supports
  mu_b = (1 + headroom) r_h, approached at most at ``rise_per_s``. The MPC keeps every foot inside mu_b's
  cone, so the feet reach such ratios only when the cone binds, that is when the robot is asked for more force
  than it believes it can give: the belief probes upward only when it is short;
- it falls when a foot slips: mu_b <- max(mu_min, slip_factor mu_b), and the belief that slipped becomes a
  ceiling c; later rises stop at ``ceiling_share`` c, and c relaxes up at ``ceiling_relax_per_s`` (the ground
  may change under the robot), so after a slip the belief settles below what slipped instead of cycling;
- mu_min <= mu_b <= mu_max always.

A foot is tested while it is in stance past its touchdown (``settle_s``) and before its lift-off
(``lift_s``), carrying at least ``load_n``: a foot that does not slip moves at under 0.04 m/s then (p99,
measured pushing a fixed box), while touchdown and lift-off reach 0.7 m/s without any slip. It slips when
its horizontal speed exceeds ``slip_speed_mps`` for ``slip_ticks`` ticks in a row while it uses at least
``slip_ratio_share`` of the belief's cone: on mu 0.5 ground a foot landing from a 0.4 m/s trot still slid at
0.15-0.3 m/s 46-56 ms after touchdown with a ratio of 0.1 to 0.22 (never on mu 1.0), which says how it landed,
not how much traction the ground gives; hence also ``settle_s`` = 80 ms. One slip event counts once: another
is not counted for ``refractory_s``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from protocol.errors import FieldError


@dataclass(frozen=True, slots=True)
class FrictionParams:
    """The belief's bounds and rates (coefficients dimensionless, speeds m/s, forces N, times s)."""

    mu_default: float = 0.35
    mu_min: float = 0.2
    mu_max: float = 0.8
    headroom: float = 0.2
    """a held ratio r supports a belief of (1 + headroom) r"""
    hold_s: float = 0.25
    """time constant of the held ratio's low-pass filter"""
    rise_per_s: float = 0.2
    """fastest rise of the belief, 1/s"""
    quiet_s: float = 1.0
    """no rise for this long after a slip"""
    slip_factor: float = 0.85
    ceiling_share: float = 0.95
    ceiling_relax_per_s: float = 0.005
    slip_speed_mps: float = 0.1
    slip_ticks: int = 3
    slip_ratio_share: float = 0.5
    refractory_s: float = 0.5
    settle_s: float = 0.08
    lift_s: float = 0.06
    load_n: float = 15.0

    def __post_init__(self) -> None:
        if not 0 < self.mu_min <= self.mu_default <= self.mu_max <= 2:
            raise FieldError(
                "mu_min, mu_default, mu_max",
                f"need 0 < mu_min <= mu_default <= mu_max <= 2, got {self.mu_min}, {self.mu_default}, "
                f"{self.mu_max}",
            )
        for name in ("slip_factor", "ceiling_share", "slip_ratio_share"):
            if not 0 < getattr(self, name) <= 1:
                raise FieldError(name, f"must be in (0, 1], got {getattr(self, name)}")
        for name in ("hold_s", "slip_speed_mps"):
            if not getattr(self, name) > 0:
                raise FieldError(name, f"must be > 0, got {getattr(self, name)}")
        for name in ("headroom", "rise_per_s", "quiet_s", "ceiling_relax_per_s", "settle_s", "lift_s",
                     "load_n", "refractory_s"):  # fmt: skip
            if not getattr(self, name) >= 0:
                raise FieldError(name, f"must be >= 0, got {getattr(self, name)}")
        if self.slip_ticks < 1:
            raise FieldError("slip_ticks", f"must be >= 1, got {self.slip_ticks}")


def _floats(x: np.ndarray | Sequence[float]) -> list[float]:
    """(4,) as Python floats: an array's ``tolist``, a sequence as it is."""
    return x.tolist() if isinstance(x, np.ndarray) else list(x)


class FrictionBelief:
    """mu_b and what it is learnt from; ``update`` once per control tick."""

    def __init__(self, params: FrictionParams = FrictionParams()) -> None:
        self.params = params
        self.mu = params.mu_default
        """the belief mu_b"""
        self.ceiling = params.mu_max
        """the belief at the last slip, relaxing up to mu_max"""
        self.held = 0.0
        """r_h: the traction ratio held without slipping"""
        self.slips = 0
        """how many slips it detected"""
        self._fast_ticks = [0, 0, 0, 0]
        """consecutive ticks each foot has been fast while tested"""
        self._since_slip_s = np.inf

    def tested(
        self,
        stance_age_s: np.ndarray | Sequence[float],
        stance_left_s: np.ndarray | Sequence[float],
        foot_force_n: np.ndarray | Sequence[float],
    ) -> list[bool]:
        """(4,): the feet whose velocity says whether they slip (see the module docstring)."""
        p = self.params
        return [
            age >= p.settle_s and left >= p.lift_s and load >= p.load_n
            for age, left, load in zip(
                _floats(stance_age_s), _floats(stance_left_s), _floats(foot_force_n), strict=True
            )
        ]  # fmt: skip

    def update(
        self,
        stance_age_s: np.ndarray,
        stance_left_s: np.ndarray,
        foot_force_n: np.ndarray | Sequence[float],
        foot_speed_mps: np.ndarray | Sequence[float],
        ratio: np.ndarray | Sequence[float],
        dt_s: float,
    ) -> bool:
        """One tick; returns whether a foot slipped.

        stance_age_s, stance_left_s: (4,) time since touchdown and to lift-off, s (both 0 in swing);
        foot_force_n: (4,) measured normal force on each foot, N; foot_speed_mps: (4,) horizontal speed of
        each foot, m/s; ratio: (4,) ||f_xy|| / f_z of the forces the legs apply. The four feet are looked at
        in plain floats: cheaper than numpy calls on 4-vectors.
        """
        p = self.params
        tested = self.tested(stance_age_s, stance_left_s, foot_force_n)
        ratio = _floats(ratio)
        least_ratio = p.slip_ratio_share * self.mu
        speeds = _floats(foot_speed_mps)
        self._fast_ticks = [
            n + 1 if on and speed > p.slip_speed_mps and r >= least_ratio else 0
            for n, on, speed, r in zip(self._fast_ticks, tested, speeds, ratio, strict=True)
        ]
        if max(self._fast_ticks) >= p.slip_ticks and self._since_slip_s >= p.refractory_s:
            self.slips += 1
            self.ceiling = self.mu
            self.mu = max(p.mu_min, p.slip_factor * self.mu)
            self.held = min(self.held, self.mu / (1.0 + p.headroom))
            self._fast_ticks = [0, 0, 0, 0]
            self._since_slip_s = 0.0
            return True
        self._since_slip_s += dt_s
        self.ceiling = min(p.mu_max, self.ceiling + p.ceiling_relax_per_s * dt_s)
        if any(tested):
            r_max = max(r if on else 0.0 for r, on in zip(ratio, tested, strict=True))
            self.held += min(1.0, dt_s / p.hold_s) * (r_max - self.held)
        if self._since_slip_s >= p.quiet_s:
            target = min((1.0 + p.headroom) * self.held, p.ceiling_share * self.ceiling, p.mu_max)
            if target > self.mu:
                self.mu += min(target - self.mu, p.rise_per_s * dt_s)
        return False


DEFAULT_FRICTION = FrictionParams()
