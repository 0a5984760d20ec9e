"""The participant skeleton's tick backlog: which tick a coordinator handles next."""

from __future__ import annotations

from protocol.messages import WorldTick
from protocol.participant import TickBacklog


def _tick(step: int) -> WorldTick:
    return WorldTick(step=step, previous_step=step - 1, sim_time_s=0.002 * step, allocation_step=-1,
                     robots=("r1",), reporting=())  # fmt: skip


def test_next_in_order_returns_each_tick_while_the_backlog_is_short() -> None:
    ticks = TickBacklog()
    ticks.add(_tick(step) for step in range(4))
    assert [ticks.next_in_order(backlog=3).step for _ in range(4)] == [0, 1, 2, 3]
    assert ticks.next_in_order(backlog=3) is None


def test_next_in_order_skips_to_the_newest_past_the_backlog() -> None:
    ticks = TickBacklog()
    ticks.add(_tick(step) for step in range(6))
    tick = ticks.next_in_order(backlog=2)
    assert tick is not None and tick.step == 5  # 0 to 4 skipped: five behind it, more than two
    assert len(ticks) == 0
    ticks.add([_tick(6), _tick(7), _tick(8)])
    assert [ticks.next_in_order(backlog=2).step for _ in range(3)] == [6, 7, 8]  # two behind: kept
