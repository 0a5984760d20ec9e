"""The debounced contact flag: a low-passed press, on/off hysteresis, and a hold time before it turns off."""

from __future__ import annotations

import math

import pytest

from protocol.errors import FieldError
from robot_agent.contact import ContactDebounce, ContactState

DT_S = 0.002
PARAMS = ContactDebounce(on_n=1.0, off_n=0.5, off_after_s=0.05, filter_s=0.02)


def _feed(state: ContactState, press_n: float, seconds: float) -> list[bool]:
    """The flag at every tick of ``seconds`` of a constant raw press."""
    return [state.update(press_n, DT_S) for _ in range(round(seconds / DT_S))]


def test_a_press_above_the_on_threshold_turns_the_flag_on_once_the_filter_passes_it() -> None:
    state = ContactState(PARAMS)
    flags = _feed(state, 2.0, 0.1)
    # p_f = 2 (1 - (1 - dt/tau)^k) crosses 1 N after k = ln 2 / -ln(1 - dt/tau) ticks, not at the first one
    first_on = flags.index(True) + 1
    assert first_on == math.ceil(math.log(0.5) / math.log(1 - DT_S / PARAMS.filter_s))
    assert all(flags[first_on - 1 :])


def test_the_filter_is_a_first_order_low_pass_with_time_constant_filter_s() -> None:
    state = ContactState(PARAMS)
    state.update(10.0, DT_S)
    assert state.press_n == pytest.approx(10.0 * DT_S / PARAMS.filter_s)
    state.update(10.0, 1.0)  # a step longer than tau: the filter takes the press whole, it does not overshoot
    assert state.press_n == pytest.approx(10.0)


def test_a_press_between_the_thresholds_does_not_turn_the_flag_on() -> None:
    state = ContactState(PARAMS)
    assert not any(_feed(state, 0.8, 1.0))  # above off_n, below on_n: out of contact it stays out
    assert state.press_n == pytest.approx(0.8)


def test_a_press_between_the_thresholds_keeps_the_flag_on() -> None:
    state = ContactState(PARAMS)
    _feed(state, 2.0, 0.2)
    assert all(_feed(state, 0.8, 1.0))  # fallen under on_n but not under off_n: in contact it stays in


def test_the_flag_turns_off_only_after_the_press_stays_under_off_n_for_off_after_s() -> None:
    state = ContactState(PARAMS)
    _feed(state, 2.0, 0.2)
    flags = _feed(state, 0.0, 0.3)
    ticks_to_fall = next(i for i in range(len(flags)) if 2.0 * (1 - DT_S / PARAMS.filter_s) ** (i + 1) < 0.5)
    first_off = flags.index(False)
    # the filtered press falls under 0.5 N, then it must stay there off_after_s before the flag drops
    assert first_off == pytest.approx(ticks_to_fall + PARAMS.off_after_s / DT_S, abs=1)
    assert not any(flags[first_off:])


def test_a_short_dip_under_off_n_is_forgiven_when_the_press_comes_back() -> None:
    state = ContactState(PARAMS)
    _feed(state, 2.0, 0.2)
    for _ in range(20):  # dips of 0.04 s to nothing, each followed by 0.04 s of a firm press
        assert all(_feed(state, 0.0, 0.04))
        assert all(_feed(state, 2.0, 0.04))


def test_the_time_under_off_n_restarts_when_the_press_rises_between_the_thresholds() -> None:
    params = ContactDebounce(on_n=1.0, off_n=0.5, off_after_s=0.05, filter_s=DT_S)  # no filtering
    state = ContactState(params)
    state.update(2.0, DT_S)
    assert all(_feed(state, 0.2, 0.04))  # under off_n for 0.04 s of 0.05
    assert all(_feed(state, 0.7, 0.01))  # back between the thresholds: the count starts again
    assert all(_feed(state, 0.2, 0.04))
    assert not any(_feed(state, 0.2, 0.02)[-1:])


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"on_n": 1.0, "off_n": 1.0}, "off_n"), ({"on_n": 1.0, "off_n": -0.1}, "off_n"),
    ({"off_after_s": -0.01}, "off_after_s"), ({"filter_s": 0.0}, "filter_s"),
    ({"filter_s": math.nan}, "filter_s"),
])  # fmt: skip
def test_thresholds_are_validated_with_the_fields_name(kwargs: dict, field: str) -> None:
    values = {"on_n": 1.0, "off_n": 0.5, "off_after_s": 0.05, "filter_s": 0.02} | kwargs
    with pytest.raises(FieldError) as caught:
        ContactDebounce(**values)
    assert caught.value.field == field
