"""The participant skeleton's tick queue: which tick a coordinator or an agent handles next."""

from __future__ import annotations

from protocol.messages import WorldTick
from protocol.participant import TickInbox


def _tick(step: int) -> WorldTick:
    return WorldTick(step=step, sim_time_s=0.002 * step, allocation_step=-1, robots=("r1",))


def test_newest_returns_the_last_tick_queued_and_the_ones_it_skips_oldest_first() -> None:
    inbox = TickInbox()
    for step in (3, 4, 5):
        inbox.put(_tick(step))
    tick, skipped = inbox.newest()
    assert tick is not None and tick.step == 5
    assert [t.step for t in skipped] == [3, 4]


def test_newest_drops_a_wake_up_behind_a_tick_and_returns_none_for_a_wake_up_alone() -> None:
    inbox = TickInbox()
    inbox.put(_tick(7))
    inbox.wake()
    tick, skipped = inbox.newest()
    assert tick is not None and tick.step == 7 and skipped == ()
    inbox.wake()
    assert inbox.newest() == (None, ())


def test_next_in_order_returns_each_tick_while_the_backlog_is_short() -> None:
    inbox = TickInbox()
    for step in range(4):
        inbox.put(_tick(step))
    assert [inbox.next_in_order(backlog=3).step for _ in range(4)] == [0, 1, 2, 3]


def test_next_in_order_skips_to_the_newest_past_the_backlog_and_keeps_a_wake_up_it_meets() -> None:
    inbox = TickInbox()
    for step in range(6):
        inbox.put(_tick(step))
    inbox.wake()
    inbox.put(_tick(6))
    tick = inbox.next_in_order(backlog=2)
    assert tick is not None and tick.step == 5  # skipped 0 to 4, and stopped at the wake-up
    late = inbox.next_in_order(backlog=2)
    assert late is not None and late.step == 6
    assert inbox.next_in_order(backlog=2) is None  # the wake-up, kept
