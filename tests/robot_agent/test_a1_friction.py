"""The A1's friction belief: slips lower it, force held without slipping raises it, always within bounds."""

from __future__ import annotations

import numpy as np
import pytest

from robot_agent.a1.friction import FrictionBelief, FrictionParams

DT = 0.002
MID_STANCE = (np.full(4, 0.1), np.full(4, 0.1))
"""every foot 0.1 s after touchdown and 0.1 s before lift-off: tested"""
LOADED = np.full(4, 30.0)


def _hold(belief: FrictionBelief, ratio: float, seconds: float, speed: float = 0.0) -> int:
    slips = 0
    for _ in range(round(seconds / DT)):
        slips += belief.update(*MID_STANCE, LOADED, np.full(4, speed), np.full(4, ratio), DT)
    return slips


def test_it_starts_at_the_conservative_default() -> None:
    assert FrictionBelief().mu == FrictionParams().mu_default


def test_a_ratio_held_at_the_belief_without_slipping_raises_it_at_a_bounded_rate_up_to_its_cap() -> None:
    belief = FrictionBelief()
    p = belief.params
    _hold(belief, belief.mu, 0.5)  # the MPC's cone binds: the feet use all the belief allows
    assert belief.mu > p.mu_default
    cap = p.ceiling_share * p.mu_max
    for _ in range(100):
        if belief.mu >= cap - 1e-9:
            break
        mu = belief.mu
        _hold(belief, belief.mu, 0.1)
        assert mu < belief.mu <= mu + p.rise_per_s * 0.1 + 1e-12
    assert belief.mu == pytest.approx(cap)


def test_a_low_ratio_held_does_not_raise_it() -> None:
    belief = FrictionBelief()
    _hold(belief, 0.5 * belief.mu, 3.0)  # trotting freely: far inside the cone
    assert belief.mu == belief.params.mu_default


def test_it_never_rises_past_mu_max() -> None:
    belief = FrictionBelief()
    for _ in range(40):
        _hold(belief, belief.mu, 0.5)
    assert belief.mu <= belief.params.mu_max


def test_a_slip_lowers_it_and_it_settles_below_what_slipped() -> None:
    belief = FrictionBelief()
    for _ in range(100):
        if belief.mu >= 0.6:
            break
        _hold(belief, belief.mu, 0.1)
    slipped_at = belief.mu
    assert slipped_at >= 0.6
    assert _hold(belief, belief.mu, 3 * DT, speed=0.3) == 1  # three ticks in a row
    p = belief.params
    assert belief.mu == pytest.approx(p.slip_factor * slipped_at, rel=1e-2)
    _hold(belief, belief.mu, 4.0)
    assert p.slip_factor * slipped_at < belief.mu < slipped_at  # the ceiling holds it below the slip
    _hold(belief, belief.mu, 20.0)
    assert belief.mu > slipped_at  # but relaxes: the ground may have changed


def test_repeated_slips_stop_at_mu_min_and_one_slip_counts_once() -> None:
    belief = FrictionBelief()
    _hold(belief, belief.mu, 0.4, speed=0.5)
    assert belief.slips == 1  # within the refractory time
    _hold(belief, belief.params.mu_max, 5.0, speed=0.5)
    assert belief.slips > 5 and belief.mu == belief.params.mu_min


def test_a_foot_sliding_at_a_low_traction_ratio_is_not_a_slip() -> None:
    belief = FrictionBelief()
    _hold(belief, 0.2 * belief.mu, 1.0, speed=0.3)  # still sliding from its touchdown
    assert belief.slips == 0


def test_touchdown_lift_off_and_unloaded_feet_are_not_taken_for_slips() -> None:
    belief = FrictionBelief()
    fast = np.full(4, 0.7)
    for age, left, load in ((0.01, 0.2, 30.0), (0.2, 0.01, 30.0), (0.1, 0.1, 5.0)):
        for _ in range(50):
            belief.update(np.full(4, age), np.full(4, left), np.full(4, load), fast, np.zeros(4), DT)
    assert belief.slips == 0 and belief.mu == belief.params.mu_default


def test_a_brief_speed_spike_is_not_a_slip() -> None:
    belief = FrictionBelief()
    for tick in range(300):
        speed = 0.5 if tick % 3 == 0 else 0.0  # never three fast ticks in a row
        belief.update(*MID_STANCE, LOADED, np.full(4, speed), np.zeros(4), DT)
    assert belief.slips == 0


def test_params_are_validated_with_the_fields_name() -> None:
    with pytest.raises(ValueError, match="mu_default"):
        FrictionParams(mu_default=0.9)
    with pytest.raises(ValueError, match="slip_factor"):
        FrictionParams(slip_factor=1.5)
    with pytest.raises(ValueError, match="slip_ticks"):
        FrictionParams(slip_ticks=0)
