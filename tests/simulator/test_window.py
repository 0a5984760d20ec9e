"""The simulator's window over its latest command latencies."""

from __future__ import annotations

import numpy as np
import pytest

from protocol.errors import FieldError
from simulator.window import RecentSamples


def test_it_keeps_only_the_latest_samples() -> None:
    window = RecentSamples(3)
    for value in range(1, 6):
        window.add(float(value))
    assert len(window) == 3
    assert sorted(window.values()) == [3.0, 4.0, 5.0]


def test_before_it_is_full_it_holds_only_what_was_added() -> None:
    window = RecentSamples(100)
    window.add(2.0)
    window.add(4.0)
    assert len(window) == 2
    assert np.median(window.values()) == 3.0


def test_a_window_needs_room_for_a_sample() -> None:
    with pytest.raises(FieldError, match="size: must be >= 1"):
        RecentSamples(0)
