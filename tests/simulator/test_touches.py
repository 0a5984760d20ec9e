"""The touch watch: one event per touch, however long it lasts or however it chatters."""

from __future__ import annotations

import pytest

from simulator.touches import TouchWatch


def test_a_touch_that_lasts_or_chatters_counts_once_and_a_new_one_after_a_clear_spell() -> None:
    watch = TouchWatch(clear_steps=10)
    assert watch.update(0, {"r2", "r1"}) == ["r1", "r2"]
    assert watch.update(1, {"r1"}) == []  # still touching
    assert watch.update(5, {"r1", "r2"}) == []  # r2 off for 4 ticks: the same touch chattering
    assert watch.update(16, {"r1"}) == ["r1"]  # clear for 10 ticks and more: another touch
    assert watch.update(17, set()) == []


def test_a_robot_gone_and_back_starts_clear() -> None:
    watch = TouchWatch(clear_steps=100)
    watch.update(0, {"r1"})
    watch.forget("r1")
    assert watch.update(1, {"r1"}) == ["r1"]


def test_a_watch_that_would_count_every_tick_is_refused() -> None:
    with pytest.raises(ValueError, match="clear_steps"):
        TouchWatch(clear_steps=0)
