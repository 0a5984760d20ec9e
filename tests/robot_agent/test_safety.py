"""The agent's allocation gate: fresh allocations are acted on, stale or orphaned ones never."""

from __future__ import annotations

import pytest

from protocol.errors import FieldError
from robot_agent.safety import AllocationGate, SafetyConfig

PERIOD_S = 0.002  # 500 Hz control: 0.1 s is 50 ticks


def test_an_allocation_up_to_0_1_s_old_is_used_and_an_older_one_is_stale() -> None:
    gate = AllocationGate(SafetyConfig(), PERIOD_S)
    assert gate.usable(tick_step=105, allocation_step=100)
    assert gate.usable(tick_step=150, allocation_step=100)  # exactly 0.1 s
    assert not gate.usable(tick_step=151, allocation_step=100)
    assert gate.safe_ticks == 1
    assert gate.usable(tick_step=152, allocation_step=150)  # a fresh one: acting again


def test_no_allocation_yet_is_not_usable_and_not_counted_as_a_fault() -> None:
    gate = AllocationGate(SafetyConfig(), PERIOD_S)
    assert not gate.usable(tick_step=3, allocation_step=-1)
    assert gate.safe_ticks == 0


def test_allocations_made_before_a_participant_left_are_void_and_later_ones_count() -> None:
    gate = AllocationGate(SafetyConfig(), PERIOD_S)
    for step in (90, 95, 100):
        gate.seen(step)
    gate.participant_left("coordinator")
    assert not gate.usable(tick_step=101, allocation_step=100)  # fresh by age, but its author is gone
    assert not gate.usable(tick_step=101, allocation_step=95)
    gate.seen(400)  # a restarted coordinator's first allocation
    assert gate.usable(tick_step=401, allocation_step=400)


def test_the_age_limit_is_checked() -> None:
    with pytest.raises(FieldError, match="max_allocation_age_s: must be in"):
        SafetyConfig(max_allocation_age_s=0.0)
