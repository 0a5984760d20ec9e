"""The desired planar trajectory of the object's reference point: q_d(t) = [x, y, yaw] and its derivatives.

Every trajectory moves only on [start_s, end_s], starts and ends at rest (zero velocity and acceleration),
holds its first pose before start_s and its last pose after end_s, and has position, velocity and
acceleration continuous in t everywhere.

* ``waypoints`` and ``line`` (two waypoints): each coordinate is a quintic polynomial per segment between
  consecutive waypoints, through both waypoints, with acceleration 0 at every waypoint and velocity 0 at
  the first and last one and, at an interior waypoint, the mean of the slopes (Δq/Δt) of the two segments
  that meet there. Matching value, velocity and acceleration at the waypoints makes the whole curve C2.
* ``arc`` and ``figure8``: a geometric path P(s), s in [0, 1], traversed with the quintic time scaling
  s = 10τ³ − 15τ⁴ + 6τ⁵, τ = (t − t0)/(t1 − t0) clamped to [0, 1], whose ṡ and s̈ vanish at both ends.
  Derivatives are exact by the chain rule: d/dt P = P' ṡ, d²/dt² P = P'' ṡ² + P' s̈.
  Arc: P(s) = c + r (cos θ, sin θ), θ = start_angle + sweep s.
  Figure eight (Gerono lemniscate): P(s) = c + (ax sin φ, ay sin 2φ), φ = 2π laps s, so it starts and ends
  at the centre, crosses itself there once per lap, and ax, ay are its half extents along x and y.

Yaw "given" interpolates the waypoints' yaw column like x and y (taken literally, no wrapping), or for an
arc or figure eight is the constant ``yaw0``. Yaw "tangent" is the heading ψ = atan2(y', x') of the path's
derivative, continuous (never jumps by 2π), with exact rates from dψ = (x' y'' − y' x'') / (x'² + y'²).
For arc and figure eight, ψ is taken w.r.t. the path parameter s (P' never vanishes there), so yaw is C2
like x and y. For waypoints it is taken w.r.t. t: yaw and its rate are continuous at interior waypoints but
its acceleration is not, and its rate jumps when the motion starts and stops (a rest-to-rest curve turns
on the spot at zero speed); at rest the heading is the direction of the jerk, which is the direction in
which the curve leaves or approaches a rest point. The branch of ψ is the one nearest the chord direction
of the current segment, which assumes the path does not turn by more than π away from its chord.
"""

from __future__ import annotations

import bisect
import itertools
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from protocol.errors import FieldError
from protocol.scenario import TrajectorySpec

START_LOOK_S = 1.0
"""before the path moves, the way to go is where its first this many seconds of motion lead"""

# Below this speed (m/s, or m per unit of path parameter) the velocity's direction is rounding noise.
_REST_SPEED = 1e-9


@dataclass(frozen=True, slots=True)
class TrajectorySample:
    """q_d and its time derivatives at one instant; each a read-only float array of shape (3,).

    ``q``: [x (m), y (m), yaw (rad)]; ``qd``: [m/s, m/s, rad/s]; ``qdd``: [m/s², m/s², rad/s²].
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    def __post_init__(self) -> None:
        for name in ("q", "qd", "qdd"):
            array = np.array(getattr(self, name), dtype=float)
            if array.shape != (3,):
                raise FieldError(name, f"expected shape (3,), got {array.shape}")
            # Samples are cached and shared (the poses held before the start and after the end).
            array.setflags(write=False)
            object.__setattr__(self, name, array)


class Trajectory(ABC):
    """q_d(t) for every t; build one with :meth:`from_spec`."""

    def __init__(self, start_s: float, end_s: float) -> None:
        self._start_s = start_s
        self._end_s = end_s

    @staticmethod
    def from_spec(spec: TrajectorySpec) -> Trajectory:
        """The trajectory described by a validated ``spec``."""
        if spec.kind in ("waypoints", "line"):
            return _WaypointTrajectory(spec)
        return _PathTrajectory(spec)

    @property
    def start_s(self) -> float:
        """Time (s) at which the motion starts."""
        return self._start_s

    @property
    def end_s(self) -> float:
        """Time (s) at which the motion ends."""
        return self._end_s

    @property
    def duration_s(self) -> float:
        """end_s − start_s, s."""
        return self._end_s - self._start_s

    def sample(self, t_s: float) -> TrajectorySample:
        """q_d, q̇_d, q̈_d at time ``t_s`` (s, finite)."""
        if not math.isfinite(t_s):
            raise FieldError("t_s", f"must be finite, got {t_s}")
        return self._sample(t_s)

    def way_to_go(self, t_s: float, q: np.ndarray) -> np.ndarray:
        """(2,) world, any length: the way an object at ``q`` (3,) is to go at ``t_s``. While the path moves,
        its desired velocity; before it starts, where its first ``START_LOOK_S`` of motion lead (a team placed
        while the path waits is placed for the motion to come); after it ends, or where it never moves,
        toward the desired position (zero there)."""
        desired = self.sample(t_s)
        if float(np.linalg.norm(desired.qd[:2])) > 1e-6:
            return np.asarray(desired.qd[:2], float)
        if t_s < self.start_s:
            start = self.sample(self.start_s).q[:2]
            ahead = self.sample(min(self.end_s, self.start_s + START_LOOK_S)).q[:2] - start
            if float(np.linalg.norm(ahead)) > 1e-9:
                return np.asarray(ahead, float)
        return np.nan_to_num(np.asarray(desired.q[:2] - q[:2], float))

    @abstractmethod
    def _sample(self, t_s: float) -> TrajectorySample: ...


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    """z component of the cross product of two planar vectors of shape (2,)."""
    return float(a[0] * b[1] - a[1] * b[0])


def _heading_rates(d1: np.ndarray, d2: np.ndarray, d3: np.ndarray) -> tuple[float, float]:
    """dψ/dσ and d²ψ/dσ² of the heading ψ = atan2(d1[1], d1[0]) of a planar curve.

    d1, d2, d3: first, second and third derivative of the curve w.r.t. its parameter σ, shape (2,) each;
    d1 must not vanish.
    """
    numerator = _cross(d1, d2)
    speed_sq = float(d1 @ d1)
    rate = numerator / speed_sq
    rate_d = _cross(d1, d3) / speed_sq - 2.0 * numerator * float(d1 @ d2) / speed_sq**2
    return rate, rate_d


def _nearest_branch(angle: float, reference: float) -> float:
    """``angle`` + 2πk (rad) for the integer k that brings it nearest ``reference``."""
    return angle + 2 * math.pi * round((reference - angle) / (2 * math.pi))


def _monomial_derivatives(u: float) -> np.ndarray:
    """Row k = 0..3 holds d^k/du^k of [1, u, u², u³, u⁴, u⁵] at ``u``; shape (4, 6)."""
    rows = np.zeros((4, 6))
    for k in range(4):
        for i in range(k, 6):
            rows[k, i] = math.perm(i, k) * u ** (i - k)
    return rows


def _quintic_coefficients(
    p0: np.ndarray, v0: np.ndarray, p1: np.ndarray, v1: np.ndarray, durations: np.ndarray
) -> np.ndarray:
    """Coefficients of c0 + c1 u + ... + c5 u⁵ with value p0, velocity v0 at u = 0, p1 and v1 at u = T, and
    acceleration 0 at both; T may be negative (a polynomial about the segment's end).

    p0, v0, p1, v1: shape (m, 3); durations: T, shape (m,), nonzero. Returns shape (m, 6, 3).
    """
    t = durations[:, None]
    h = p1 - p0
    coefficients = np.zeros((len(durations), 6, 3))
    coefficients[:, 0] = p0
    coefficients[:, 1] = v0
    coefficients[:, 3] = (20 * h - (8 * v1 + 12 * v0) * t) / (2 * t**3)
    coefficients[:, 4] = (-30 * h + (14 * v1 + 16 * v0) * t) / (2 * t**4)
    coefficients[:, 5] = (12 * h - 6 * (v1 + v0) * t) / (2 * t**5)
    return coefficients


def _chord_headings(points: np.ndarray) -> np.ndarray:
    """Unwrapped direction (rad) of each segment's chord in the xy plane; points shape (n, 3) -> (n − 1,).

    A segment whose ends coincide in xy (the object only turns) takes the previous segment's direction,
    or the first real chord's if there is none before it; 0 if no segment has a chord.
    """
    chords = np.diff(points[:, :2], axis=0)
    has_chord = np.hypot(chords[:, 0], chords[:, 1]) > _REST_SPEED
    if not has_chord.any():
        return np.zeros(len(chords))
    index = np.arange(len(chords))
    source = np.maximum.accumulate(np.where(has_chord, index, np.flatnonzero(has_chord)[0]))
    return np.unwrap(np.arctan2(chords[source, 1], chords[source, 0]))


class _WaypointTrajectory(Trajectory):
    """Piecewise quintic through waypoints (kinds "waypoints" and "line")."""

    def __init__(self, spec: TrajectorySpec) -> None:
        times = np.asarray(spec.times_s, dtype=float)  # (n,)
        points = np.asarray(spec.points, dtype=float)  # (n, 3)
        super().__init__(float(times[0]), float(times[-1]))
        durations = np.diff(times)  # (n − 1,)
        slopes = np.diff(points, axis=0) / durations[:, None]  # (n − 1, 3)
        velocities = np.zeros_like(points)
        velocities[1:-1] = 0.5 * (slopes[:-1] + slopes[1:])
        self._times = times
        self._tangent = spec.yaw == "tangent"
        # Each segment's polynomial twice: in u = t - t_k and in u = t - t_(k+1), each used on the half of
        # the segment next to its origin. Near a rest waypoint the velocity is then a sum of tiny terms
        # rather than the cancellation of O(1) ones, which keeps the tangent heading's rates accurate.
        self._from_start = _quintic_coefficients(
            points[:-1], velocities[:-1], points[1:], velocities[1:], durations
        )
        self._from_end = _quintic_coefficients(
            points[1:], velocities[1:], points[:-1], velocities[:-1], -durations
        )
        self._chord_yaw = _chord_headings(points)
        self._first = self._at_rest(points[0], _monomial_derivatives(0.0) @ self._from_start[0], segment=0)
        last = len(durations) - 1
        self._last = self._at_rest(
            points[-1], _monomial_derivatives(0.0) @ self._from_end[last], segment=last
        )

    def _at_rest(self, pose: np.ndarray, derivatives: np.ndarray, segment: int) -> TrajectorySample:
        """The exact ``pose`` held at an end; when the yaw is tangent, the heading the curve has there.

        derivatives: of the curve w.r.t. t at that end, orders 0..3, shape (4, 3).
        """
        q = pose.copy()
        if self._tangent:
            q[2] = self._tangent_yaw(segment, derivatives)[0]
        return TrajectorySample(q, np.zeros(3), np.zeros(3))

    def _tangent_yaw(self, segment: int, derivatives: np.ndarray) -> tuple[float, float, float]:
        """Heading (rad), its rate and acceleration from the xy derivatives 0..3 w.r.t. t, shape (4, 3)."""
        velocity, acceleration, jerk = derivatives[1, :2], derivatives[2, :2], derivatives[3, :2]
        reference = float(self._chord_yaw[segment])
        if np.hypot(*velocity) > _REST_SPEED:
            rate, rate_d = _heading_rates(velocity, acceleration, jerk)
            return _nearest_branch(math.atan2(velocity[1], velocity[0]), reference), rate, rate_d
        # At a rest waypoint velocity and acceleration are both zero, so the velocity next to it is a
        # positive multiple of the jerk: the jerk gives the direction of departure or arrival.
        if np.hypot(*jerk) > _REST_SPEED:
            return _nearest_branch(math.atan2(jerk[1], jerk[0]), reference), 0.0, 0.0
        return reference, 0.0, 0.0

    def _sample(self, t_s: float) -> TrajectorySample:
        if t_s <= self.start_s:
            return self._first
        if t_s >= self.end_s:
            return self._last
        # side="right": a sample at an interior waypoint's time starts the next segment, at u = 0, where
        # the polynomial's value is exactly the waypoint.
        segment = int(np.searchsorted(self._times, t_s, side="right")) - 1
        start, end = self._times[segment], self._times[segment + 1]
        if t_s - start <= end - t_s:
            derivatives = _monomial_derivatives(t_s - start) @ self._from_start[segment]  # (4, 3)
        else:
            derivatives = _monomial_derivatives(t_s - end) @ self._from_end[segment]
        q, qd, qdd = derivatives[0], derivatives[1], derivatives[2]
        if self._tangent:
            q[2], qd[2], qdd[2] = self._tangent_yaw(segment, derivatives)
        return TrajectorySample(q, qd, qdd)


class _PlanarPath(ABC):
    """A planar curve P(s), s in [0, 1], whose derivative w.r.t. s never vanishes."""

    @abstractmethod
    def derivatives(self, s: float) -> np.ndarray:
        """P, P', P'', P''' at ``s`` (m, m per unit s, ...), shape (4, 2)."""

    @abstractmethod
    def heading(self, s: float) -> float:
        """atan2(P'_y, P'_x) at ``s``, rad, on the branch that makes it continuous in s."""


@dataclass(frozen=True, slots=True)
class _Arc(_PlanarPath):
    """P(s) = center + radius (cos θ, sin θ), θ = start_angle + sweep s; m and rad."""

    center: tuple[float, float]
    radius: float
    start_angle: float
    sweep: float

    def derivatives(self, s: float) -> np.ndarray:
        theta = self.start_angle + self.sweep * s
        c, n = math.cos(theta), math.sin(theta)
        r, w = self.radius, self.sweep
        return np.array(
            [
                [self.center[0] + r * c, self.center[1] + r * n],
                [-r * w * n, r * w * c],
                [-r * w**2 * c, -r * w**2 * n],
                [r * w**3 * n, -r * w**3 * c],
            ]
        )

    def heading(self, s: float) -> float:
        # The direction of travel is a quarter turn ahead of the radius, counter-clockwise when sweep > 0.
        return self.start_angle + self.sweep * s + math.copysign(math.pi / 2, self.sweep)


@dataclass(frozen=True, slots=True)
class _Figure8(_PlanarPath):
    """P(s) = center + (ax sin φ, ay sin 2φ), φ = 2π laps s (Gerono lemniscate); m and rad."""

    center: tuple[float, float]
    amplitude: tuple[float, float]
    laps: int

    def _phase(self, s: float) -> tuple[float, float]:
        """φ (rad) and dφ/ds."""
        rate = 2 * math.pi * self.laps
        return rate * s, rate

    def derivatives(self, s: float) -> np.ndarray:
        phi, w = self._phase(s)
        ax, ay = self.amplitude
        c1, s1, c2, s2 = math.cos(phi), math.sin(phi), math.cos(2 * phi), math.sin(2 * phi)
        return np.array(
            [
                [self.center[0] + ax * s1, self.center[1] + ay * s2],
                [ax * w * c1, 2 * ay * w * c2],
                [-ax * w**2 * s1, -4 * ay * w**2 * s2],
                [-ax * w**3 * c1, -8 * ay * w**3 * c2],
            ]
        )

    def heading(self, s: float) -> float:
        phi, _ = self._phase(s)
        dx, dy = self.derivatives(s)[1]
        # x' = ax w cos φ. On the right lobe (cos φ >= 0) atan2 is continuous as it is. On the left lobe
        # x' < 0 and atan2 would jump by 2π where y' changes sign; atan2(−y', −x') − π is the same angle
        # modulo 2π without that jump, and both branches meet at −π/2 where cos φ = 0 (there y' < 0).
        if math.cos(phi) >= 0:
            return math.atan2(dy, dx)
        return math.atan2(-dy, -dx) - math.pi


class _PathTrajectory(Trajectory):
    """A path P(s) traversed with a quintic time scaling s(t) (kinds "arc" and "figure8")."""

    def __init__(self, spec: TrajectorySpec) -> None:
        t0, t1 = spec.times_s
        super().__init__(t0, t1)
        self._path: _PlanarPath
        if spec.kind == "arc":
            self._path = _Arc(spec.center, spec.radius_m, spec.start_angle_rad, spec.sweep_rad)
        else:
            self._path = _Figure8(spec.center, spec.amplitude, spec.laps)
        self._tangent = spec.yaw == "tangent"
        self._yaw0 = spec.yaw0_rad

    def _phase(self, t_s: float) -> tuple[float, float, float]:
        """s, ṡ (1/s), s̈ (1/s²) of the quintic time scaling; clamping τ holds the ends at rest."""
        duration = self.duration_s
        tau = min(max((t_s - self.start_s) / duration, 0.0), 1.0)
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
        sd = 30 * tau**2 * (1 - tau) ** 2 / duration
        sdd = 60 * tau * (1 - tau) * (1 - 2 * tau) / duration**2
        return s, sd, sdd

    def _sample(self, t_s: float) -> TrajectorySample:
        s, sd, sdd = self._phase(t_s)
        p, d1, d2, d3 = self._path.derivatives(s)
        if self._tangent:
            rate, rate_d = _heading_rates(d1, d2, d3)
            yaw, yaw_d, yaw_dd = self._path.heading(s), rate * sd, rate_d * sd**2 + rate * sdd
        else:
            yaw, yaw_d, yaw_dd = self._yaw0, 0.0, 0.0
        velocity = d1 * sd
        acceleration = d2 * sd**2 + d1 * sdd
        return TrajectorySample(
            np.array([p[0], p[1], yaw]),
            np.array([velocity[0], velocity[1], yaw_d]),
            np.array([acceleration[0], acceleration[1], yaw_dd]),
        )


class Replanned(Trajectory):
    """A trajectory planned again along the way (a goal's, ``coordinator.goal``): each of ``pieces`` is the
    desired trajectory from its ``from_s`` (s) until the next piece's; the first also before its own."""

    def __init__(self, pieces: list[tuple[float, Trajectory]]) -> None:
        if not pieces:
            raise FieldError("pieces", "needs at least one trajectory")
        if any(b[0] < a[0] for a, b in itertools.pairwise(pieces)):
            raise FieldError("pieces", "must be in the order they were planned")
        super().__init__(pieces[0][1].start_s, pieces[-1][1].end_s)
        self._from_s = [from_s for from_s, _ in pieces]
        self._pieces = [piece for _, piece in pieces]

    def _sample(self, t_s: float) -> TrajectorySample:
        return self._pieces[max(0, bisect.bisect_right(self._from_s, t_s) - 1)].sample(t_s)
