"""Steering by yaw: where no robot can push the object sideways, turn it toward its path, then push it there.

Robots pushing from one face move the object along that face's normal only; an object off its path across
that direction stays off (static and sliding friction resist the sideways part of any push). When no face
change can give the push (``coordinator.faces``: a team of one robot, or no free face to send one to), the
planar-pushing answer is to steer: the reference yaw is turned toward the path, so that pushing along the
face's normal, now turned, closes the error across, and turned back as the error closes.

With f the team's push direction and f_perp = z x f (object frame), e = q - q_d the position error,
e_along = e . f and e_perp = e . f_perp, the reference yaw is offset by

    psi* = clip(atan2(-e_perp, L + max(0, -e_along)), -psi_max, psi_max)                (pure pursuit)

aimed at a point ``look_m`` (L) beyond the object along the push, or at the desired position when the object
lags farther behind than that. Once the path holds still, the turn is traded for no motion along it (pushing
on would carry the object past a target no robot can pull it back from): only an object lagging behind its
target is steered, at the target itself, psi* = atan2(-e_perp, -e_along). The offset psi follows psi* through
a critically damped second-order filter, psi'' = w^2 (psi* - psi) - 2 w psi', so the reshaped reference q_d +
[0, 0, psi] has a continuous velocity and a bounded acceleration for the law (eq. 11 needs qd_d and qdd_d).
Steering starts once |e_perp| has stayed above ``engage_m`` for ``persist_s`` of simulated time. It ends once
|e_perp| is under ``release_m`` with psi under ``release_rad`` (the pursuit has brought it back), or once the
path holds still with the object not lagging behind; then psi* = 0 and the object is turned back. Pure: no
messages, no clocks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from protocol.errors import check_finite
from protocol.trajectory import TrajectorySample


@dataclass(frozen=True, slots=True)
class SteeringRules:
    """When and how far the reference yaw is turned (m, s, rad, rad/s)."""

    engage_m: float = 0.03
    """the error across the push that starts steering, m"""
    persist_s: float = 1.5
    """for this long without a break, s of simulated time"""
    release_m: float = 0.01
    """the error across under which steering ends, m ..."""
    release_rad: float = 0.02
    """... with the reference turned by less than this, rad (the pursuit has brought it back)"""
    look_m: float = 0.7
    """the pursuit's look-ahead along the push, m: shorter turns harder"""
    max_rad: float = 0.35
    """the largest turn of the reference yaw, rad"""
    omega_rps: float = 1.0
    """the natural frequency of the turn's filter, rad/s"""

    def __post_init__(self) -> None:
        check_finite(self, self.__dataclass_fields__, positive=True)


@dataclass(slots=True)
class Steering:
    """The steering's state: the reference yaw's offset and its rate, and since when the error has been
    large."""

    rules: SteeringRules = field(default_factory=SteeringRules)
    offset_rad: float = 0.0
    rate_rps: float = 0.0
    accel_rps2: float = 0.0
    active: bool = False
    _large_since: float | None = None

    def reshape(self, desired: TrajectorySample) -> TrajectorySample:
        """``desired`` with its yaw, yaw rate and yaw acceleration offset by the steering's. (3,) each"""
        if self.offset_rad == 0.0 and self.rate_rps == 0.0 and self.accel_rps2 == 0.0:
            return desired
        turn = np.array([0.0, 0.0, 1.0])
        return TrajectorySample(
            desired.q + self.offset_rad * turn,
            desired.qd + self.rate_rps * turn,
            desired.qdd + self.accel_rps2 * turn,
        )

    def update(
        self,
        sim_time_s: float,
        dt_s: float,
        error_body: np.ndarray,
        push_body: np.ndarray | None,
        path_moving: bool = True,
    ) -> None:
        """One step of ``dt_s``: ``error_body`` (2,) is q - q_d in the object frame (m), ``push_body`` (2,,
        unit) the way the team pushes, or None where steering cannot help (the team pushes from more than
        one face, a face change can give the push, or nobody pushes): then the turn is undone. Once the
        path holds still (not ``path_moving``), only an object lagging behind its target is steered, at
        the target itself."""
        target = 0.0
        if push_body is None:
            self._end()
        else:
            f = np.asarray(push_body, float)
            e = np.asarray(error_body, float)
            along = float(e @ f)
            across = float(e @ np.array([-f[1], f[0]]))
            r = self.rules
            if abs(across) > r.engage_m:
                if self._large_since is None:
                    self._large_since = sim_time_s
            else:
                self._large_since = None
            if self._large_since is not None and sim_time_s - self._large_since >= r.persist_s - 1e-9:
                self.active = True
            if self.active and abs(across) < r.release_m and abs(self.offset_rad) < r.release_rad:
                self._end()
            if self.active and not path_moving and -along <= r.engage_m:
                self._end()  # nothing to trade the turn for: pushing on would carry the object past
            if self.active:
                ahead = r.look_m + max(0.0, -along) if path_moving else -along
                target = min(r.max_rad, max(-r.max_rad, math.atan2(-across, ahead)))
        w = self.rules.omega_rps
        self.accel_rps2 = w * w * (target - self.offset_rad) - 2.0 * w * self.rate_rps
        self.rate_rps += self.accel_rps2 * dt_s
        self.offset_rad += self.rate_rps * dt_s
        if not self.active and abs(self.offset_rad) < 1e-6 and abs(self.rate_rps) < 1e-6:
            self.offset_rad = self.rate_rps = self.accel_rps2 = 0.0  # turned back: the path's own reference

    def _end(self) -> None:
        self.active = False
        self._large_since = None
