"""Gait contact tables, swing trajectories and footholds."""

from __future__ import annotations

import numpy as np
import pytest

from robot_agent.a1.gait import STAND, TROT, Gait
from robot_agent.a1.swing import SwingParams, foothold, swing_point

from helpers import numpy_kernels


def test_trot_moves_diagonal_pairs_together_and_never_lifts_a_pair_at_once() -> None:
    table = TROT.horizon(0.0, 0.01, 200)  # (N, 4): FR, FL, RR, RL
    np.testing.assert_array_equal(table[:, 0], table[:, 3])
    np.testing.assert_array_equal(table[:, 1], table[:, 2])
    assert table.sum(axis=1).min() == 2  # always one diagonal on the ground
    assert table[:, 0].mean() == pytest.approx(TROT.duty, abs=0.02)


def test_stand_keeps_every_foot_down_and_reports_no_swing() -> None:
    assert STAND.horizon(1.234, 0.04, 10).all()
    np.testing.assert_array_equal(STAND.swing_progress(0.7), 0.0)


def test_swing_progress_runs_from_zero_to_one_over_the_swing() -> None:
    t_lift = TROT.duty * TROT.period_s  # FR lifts off at phase = duty
    assert TROT.swing_progress(t_lift + 1e-9)[0] == pytest.approx(0.0, abs=1e-6)
    assert TROT.swing_progress(t_lift + 0.5 * TROT.swing_s)[0] == pytest.approx(0.5)


def test_gait_parameters_are_validated() -> None:
    with pytest.raises(ValueError, match="duty"):
        Gait("x", 0.4, (0.0, 0.5, 0.5, 0.0), 0.0)
    with pytest.raises(ValueError, match="offsets"):
        Gait("x", 0.4, (0.0, 0.5, 1.5, 0.0), 0.5)


def test_swing_starts_and_ends_at_rest_on_its_points_with_the_apex_halfway() -> None:
    a, b = np.array([0.0, 0.0, 0.02]), np.array([0.1, 0.05, 0.02])
    for s, point in ((0.0, a), (1.0, b)):
        pos, vel = swing_point(a, b, s, 0.2, 0.08)
        np.testing.assert_allclose(pos, point)
        np.testing.assert_allclose(vel, 0.0, atol=1e-12)
    pos, _ = swing_point(a, b, 0.5, 0.2, 0.08)
    assert pos[2] == pytest.approx(0.02 + 0.08)
    # the velocity is the derivative of the position
    eps = 1e-6
    p1, v = swing_point(a, b, 0.3, 0.2, 0.08)
    p2, _ = swing_point(a, b, 0.3 + eps, 0.2, 0.08)
    np.testing.assert_allclose((np.array(p2) - p1) / (eps * 0.2), v, rtol=1e-4)


def test_foothold_at_rest_is_under_the_hip_and_moves_ahead_with_speed() -> None:
    nominal = np.array([0.183, -0.132, 0.0])
    args = (0.1, 0.24, 0.25, SwingParams())
    rest = foothold(np.zeros(3), 0.0, nominal, np.zeros(2), np.zeros(2), 0.0, *args)
    np.testing.assert_allclose(rest, nominal[:2])
    v = np.array([0.4, 0.0])
    moving = foothold(np.zeros(3), 0.0, nominal, v, v, 0.0, *args)
    assert moving[0] == pytest.approx(0.183 + 0.4 * 0.1 + 0.5 * 0.24 * 0.4)


def test_the_gait_state_of_one_phase_computation_is_what_the_separate_queries_give() -> None:
    for gait in (TROT, STAND):
        for t in np.arange(0.0, 2.0, 0.002):
            state = gait.state(float(t))
            age, left = gait.stance_times(float(t))
            np.testing.assert_array_equal(state.stance, gait.contact(float(t)))
            np.testing.assert_array_equal(state.age_s, age)
            np.testing.assert_array_equal(state.left_s, left)
            np.testing.assert_array_equal(state.progress, gait.swing_progress(float(t)))


def test_the_plain_float_footholds_and_swing_points_equal_the_numpy_array_forms_on_random_feet() -> None:
    rng = np.random.default_rng(5)
    params = SwingParams(raibert_gain=0.05, max_offset_m=0.1)
    for _ in range(50):
        nominal = rng.normal(scale=0.2, size=(4, 3))
        lift_off, touch_down = rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
        t_td, progress = rng.uniform(0.0, 0.16, 4), rng.uniform(-0.2, 1.2, 4)  # outside [0, 1] clips
        base, v, v_des = rng.normal(size=3), rng.normal(size=2), rng.normal(size=2)
        yaw, rate = rng.uniform(-np.pi, np.pi), rng.normal()
        args = (0.24, 0.25, params)
        together = numpy_kernels.foothold(base, yaw, nominal, v, v_des, rate, t_td, *args)
        pos, vel = numpy_kernels.swing_point(lift_off, touch_down, progress, 0.16, 0.08)
        for leg in range(4):
            alone = foothold(base, yaw, nominal[leg], v, v_des, rate, float(t_td[leg]), *args)
            np.testing.assert_allclose(alone, together[leg], rtol=0, atol=1e-12)
            p, w = swing_point(lift_off[leg], touch_down[leg], float(progress[leg]), 0.16, 0.08)
            np.testing.assert_allclose(p, pos[leg], rtol=0, atol=1e-12)
            np.testing.assert_allclose(w, vel[leg], rtol=0, atol=1e-12)


def test_a_turning_foothold_is_the_nominal_foot_turned_by_the_yaw_at_touchdown_and_half_a_stance() -> None:
    nominal = np.array([0.183, -0.132, 0.0])
    yaw, rate, t_td, stance_s = 0.4, 0.5, 0.1, 0.24
    still = np.zeros(2)
    at = foothold(np.zeros(3), yaw, nominal, still, still, rate, t_td, stance_s, 0.25, SwingParams())
    heading = yaw + rate * (t_td + 0.5 * stance_s)
    turned = np.array([[np.cos(heading), -np.sin(heading)], [np.sin(heading), np.cos(heading)]]) @ nominal[:2]
    np.testing.assert_allclose(at, turned, atol=1e-15)
