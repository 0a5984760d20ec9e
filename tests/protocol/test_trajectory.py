"""The desired trajectory: exact derivatives, C2 continuity, rest at both ends, and each kind's geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from protocol.scenario import TrajectorySpec
from protocol.trajectory import Trajectory, TrajectorySample

WAYPOINTS = ((0.0, 0.0, 0.0), (1.0, 0.5, 0.3), (1.5, -0.2, -0.4), (3.0, 0.1, 1.0))
WAYPOINT_TIMES = (0.5, 3.0, 4.5, 8.0)
ARC = {
    "center": (1.0, 2.0),
    "radius_m": 1.5,
    "start_angle_rad": 0.3,
    "sweep_rad": -2.5,
    "times_s": (0.5, 7.5),
}
FIGURE8 = {"center": (0.5, -0.5), "amplitude": (2.0, 1.0), "laps": 2, "times_s": (1.0, 13.0)}

SPECS = {
    "waypoints given": TrajectorySpec(kind="waypoints", times_s=WAYPOINT_TIMES, points=WAYPOINTS),
    # the last segment turns back sharply, so the tangent heading swings through ±π
    "waypoints tangent": TrajectorySpec(
        kind="waypoints", times_s=WAYPOINT_TIMES, points=(*WAYPOINTS[:3], (-1.0, 0.1, 0.0)), yaw="tangent"
    ),
    "line given": TrajectorySpec(kind="line", times_s=(1.0, 6.0), points=((0.0, 0.0, 0.0), (1.5, 0.3, 0.2))),
    "line tangent": TrajectorySpec(
        kind="line", times_s=(1.0, 6.0), points=((0.0, 0.0, 0.0), (-1.5, -0.3, 0.0)), yaw="tangent"
    ),
    "arc given": TrajectorySpec(kind="arc", yaw0_rad=0.4, **ARC),
    "arc tangent": TrajectorySpec(kind="arc", yaw="tangent", **ARC),
    "figure8 given": TrajectorySpec(kind="figure8", yaw0_rad=-0.7, **FIGURE8),
    "figure8 tangent": TrajectorySpec(kind="figure8", yaw="tangent", **FIGURE8),
}
TANGENT = [name for name, spec in SPECS.items() if spec.yaw == "tangent"]
H = 1e-6  # s, central-difference step


def random_times(trajectory: Trajectory, count: int = 300) -> np.ndarray:
    """Times spread over the motion and a second either side of it, s."""
    rng = np.random.default_rng(1234)
    return rng.uniform(trajectory.start_s - 1.0, trajectory.end_s + 1.0, count)


def central_difference(trajectory: Trajectory, t: float) -> tuple[np.ndarray, np.ndarray]:
    before, after = trajectory.sample(t - H), trajectory.sample(t + H)
    return (after.q - before.q) / (2 * H), (after.qd - before.qd) / (2 * H)


def times_with_defined_rates(name: str, trajectory: Trajectory) -> np.ndarray:
    times = random_times(trajectory)
    if name == "waypoints tangent":
        # documented: a waypoint path's tangent heading turns on the spot, at zero speed, at start and end
        ends = np.array([trajectory.start_s, trajectory.end_s])
        times = times[np.abs(times[:, None] - ends).min(axis=1) > 1e-3]
    return times


@pytest.mark.parametrize("name", SPECS)
def test_velocity_is_the_derivative_of_position(name: str) -> None:
    trajectory = Trajectory.from_spec(SPECS[name])
    for t in times_with_defined_rates(name, trajectory):
        numeric_qd, _ = central_difference(trajectory, t)
        np.testing.assert_allclose(trajectory.sample(t).qd, numeric_qd, atol=1e-5, err_msg=f"t = {t}")


@pytest.mark.parametrize("name", SPECS)
def test_acceleration_is_the_derivative_of_velocity(name: str) -> None:
    trajectory = Trajectory.from_spec(SPECS[name])
    for t in times_with_defined_rates(name, trajectory):
        _, numeric_qdd = central_difference(trajectory, t)
        np.testing.assert_allclose(trajectory.sample(t).qdd, numeric_qdd, atol=1e-5, err_msg=f"t = {t}")


def one_sided_limits(trajectory: Trajectory, t: float) -> tuple[TrajectorySample, TrajectorySample]:
    return trajectory.sample(t - 1e-9), trajectory.sample(t + 1e-9)


@pytest.mark.parametrize(
    "name", ["waypoints given", "line given", "arc given", "figure8 given", "figure8 tangent"]
)
def test_position_velocity_and_acceleration_are_continuous_at_every_knot(name: str) -> None:
    spec = SPECS[name]
    trajectory = Trajectory.from_spec(spec)
    for t in spec.times_s:
        left, right = one_sided_limits(trajectory, t)
        for a, b in ((left.q, right.q), (left.qd, right.qd), (left.qdd, right.qdd)):
            np.testing.assert_allclose(a, b, atol=1e-6, err_msg=f"t = {t}")


def test_tangent_yaw_of_waypoints_and_its_rate_are_continuous_at_interior_waypoints() -> None:
    spec = SPECS["waypoints tangent"]
    trajectory = Trajectory.from_spec(spec)
    for t in spec.times_s[1:-1]:
        left, right = one_sided_limits(trajectory, t)
        np.testing.assert_allclose(left.q, right.q, atol=1e-6)
        np.testing.assert_allclose(left.qd, right.qd, atol=1e-6)


@pytest.mark.parametrize("name", TANGENT)
def test_tangent_yaw_never_jumps(name: str) -> None:
    trajectory = Trajectory.from_spec(SPECS[name])
    times = np.linspace(trajectory.start_s - 0.5, trajectory.end_s + 0.5, 20001)
    yaws = np.array([trajectory.sample(t).q[2] for t in times])
    assert np.abs(np.diff(yaws)).max() < 0.05


@pytest.mark.parametrize("name", ["waypoints given", "line given"])
def test_passes_exactly_through_the_waypoints_at_their_times(name: str) -> None:
    spec = SPECS[name]
    trajectory = Trajectory.from_spec(spec)
    for t, point in zip(spec.times_s, spec.points, strict=True):
        np.testing.assert_array_equal(trajectory.sample(t).q, point)


def test_interior_waypoint_velocity_is_the_mean_of_the_adjacent_slopes() -> None:
    trajectory = Trajectory.from_spec(SPECS["waypoints given"])
    points, times = np.array(WAYPOINTS), np.array(WAYPOINT_TIMES)
    slopes = np.diff(points, axis=0) / np.diff(times)[:, None]
    for k in (1, 2):
        np.testing.assert_allclose(
            trajectory.sample(times[k]).qd, (slopes[k - 1] + slopes[k]) / 2, rtol=1e-12
        )


def test_waypoint_acceleration_is_zero_at_the_waypoints() -> None:
    trajectory = Trajectory.from_spec(SPECS["waypoints given"])
    for t in WAYPOINT_TIMES:
        np.testing.assert_allclose(trajectory.sample(t).qdd, 0.0, atol=1e-12)


@pytest.mark.parametrize("name", SPECS)
def test_holds_the_first_pose_at_rest_before_the_start(name: str) -> None:
    trajectory = Trajectory.from_spec(SPECS[name])
    first = trajectory.sample(trajectory.start_s)
    for t in (trajectory.start_s - 100.0, trajectory.start_s - 1e-3):
        sample = trajectory.sample(t)
        np.testing.assert_array_equal(sample.q, first.q)
        np.testing.assert_array_equal(sample.qd, np.zeros(3))
        np.testing.assert_array_equal(sample.qdd, np.zeros(3))


@pytest.mark.parametrize("name", SPECS)
def test_holds_the_last_pose_at_rest_after_the_end(name: str) -> None:
    trajectory = Trajectory.from_spec(SPECS[name])
    last = trajectory.sample(trajectory.end_s)
    for t in (trajectory.end_s + 1e-3, trajectory.end_s + 100.0):
        sample = trajectory.sample(t)
        np.testing.assert_array_equal(sample.q, last.q)
        np.testing.assert_array_equal(sample.qd, np.zeros(3))
        np.testing.assert_array_equal(sample.qdd, np.zeros(3))


@pytest.mark.parametrize("name", [name for name in SPECS if name != "waypoints tangent"])
def test_starts_and_stops_smoothly(name: str) -> None:
    trajectory = Trajectory.from_spec(SPECS[name])
    for t in (trajectory.start_s + 1e-4, trajectory.end_s - 1e-4):
        sample = trajectory.sample(t)
        assert np.abs(sample.qd).max() < 1e-5
        assert np.abs(sample.qdd).max() < 1e-2


def test_arc_stays_on_its_circle() -> None:
    trajectory = Trajectory.from_spec(SPECS["arc given"])
    for t in random_times(trajectory):
        x, y, _ = trajectory.sample(t).q
        assert math.hypot(x - 1.0, y - 2.0) == pytest.approx(1.5, abs=1e-12)


def test_arc_sweeps_from_its_start_angle_by_its_sweep() -> None:
    trajectory = Trajectory.from_spec(SPECS["arc given"])
    (x0, y0, _), (x1, y1, _) = trajectory.sample(0.5).q, trajectory.sample(7.5).q
    assert math.atan2(y0 - 2.0, x0 - 1.0) == pytest.approx(0.3)
    assert math.atan2(y1 - 2.0, x1 - 1.0) == pytest.approx(0.3 - 2.5)


def test_tangent_yaw_of_an_arc_turns_by_the_sweep_even_a_full_turn() -> None:
    spec = TrajectorySpec(kind="arc", yaw="tangent", **(ARC | {"sweep_rad": -2 * math.pi}))
    trajectory = Trajectory.from_spec(spec)
    turned = trajectory.sample(spec.times_s[1]).q[2] - trajectory.sample(spec.times_s[0]).q[2]
    assert turned == pytest.approx(-2 * math.pi)


def test_given_yaw_of_an_arc_is_the_constant_yaw0() -> None:
    trajectory = Trajectory.from_spec(SPECS["arc given"])
    samples = [trajectory.sample(t) for t in random_times(trajectory)]
    assert all(sample.q[2] == 0.4 and sample.qd[2] == 0.0 and sample.qdd[2] == 0.0 for sample in samples)


def test_figure8_starts_and_ends_at_its_centre() -> None:
    trajectory = Trajectory.from_spec(SPECS["figure8 given"])
    for t in FIGURE8["times_s"]:
        np.testing.assert_allclose(trajectory.sample(t).q[:2], FIGURE8["center"], atol=1e-12)


def test_figure8_amplitude_is_its_half_extent() -> None:
    trajectory = Trajectory.from_spec(SPECS["figure8 given"])
    times = np.linspace(*FIGURE8["times_s"], 40001)
    xy = np.array([trajectory.sample(t).q[:2] for t in times]) - FIGURE8["center"]
    np.testing.assert_allclose(np.abs(xy).max(axis=0), FIGURE8["amplitude"], rtol=1e-6)


def test_figure8_crosses_its_centre_once_per_lap_in_between() -> None:
    # Gerono lemniscate: φ = π (mid-lap) is the self-crossing at the centre.
    trajectory = Trajectory.from_spec(SPECS["figure8 given"])
    duration = FIGURE8["times_s"][1] - FIGURE8["times_s"][0]
    tau = np.linspace(0.0, 1.0, 200001)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    t_half_lap = FIGURE8["times_s"][0] + duration * tau[np.argmin(np.abs(s - 0.25))]
    np.testing.assert_allclose(trajectory.sample(t_half_lap).q[:2], FIGURE8["center"], atol=1e-4)


@pytest.mark.parametrize("name", TANGENT)
def test_tangent_yaw_points_along_the_velocity(name: str) -> None:
    trajectory = Trajectory.from_spec(SPECS[name])
    moving = 0
    for t in random_times(trajectory):
        sample = trajectory.sample(t)
        speed = math.hypot(*sample.qd[:2])
        if speed > 1e-3:
            moving += 1
            yaw = sample.q[2]
            np.testing.assert_allclose(
                (math.cos(yaw), math.sin(yaw)), sample.qd[:2] / speed, atol=1e-9, err_msg=f"t = {t}"
            )
    assert moving > 100


def test_tangent_yaw_at_rest_faces_the_direction_of_departure() -> None:
    trajectory = Trajectory.from_spec(SPECS["line tangent"])  # from (0, 0) towards (-1.5, -0.3)
    assert trajectory.sample(0.0).q[2] == pytest.approx(math.atan2(-0.3, -1.5))


def test_start_end_and_duration_are_the_first_and_last_times() -> None:
    trajectory = Trajectory.from_spec(SPECS["waypoints given"])
    assert (trajectory.start_s, trajectory.end_s, trajectory.duration_s) == (0.5, 8.0, 7.5)


def test_samples_are_read_only() -> None:
    sample = Trajectory.from_spec(SPECS["line given"]).sample(100.0)
    with pytest.raises(ValueError):
        sample.q[0] = 1.0


def test_non_finite_time_is_rejected() -> None:
    with pytest.raises(ValueError):
        Trajectory.from_spec(SPECS["line given"]).sample(math.nan)
