"""protocol.tick_cpu: the CPU time per tick a process reports, its start-up left out."""

from __future__ import annotations

from protocol.tick_cpu import STAT_NAME, TickCpu


class FakeClock:
    def __init__(self) -> None:
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


def test_cpu_per_tick_counts_from_the_first_tick_on() -> None:
    clock = FakeClock()
    meter = TickCpu(clock)
    clock.now_s = 5.0  # the start-up: imports, the session, the spawn
    meter.tick()
    assert meter.ms_per_tick() is None
    for _ in range(4):
        clock.now_s += 0.002
        meter.tick()
    assert abs(meter.ms_per_tick() - 2.0) < 1e-9


def test_cpu_per_tick_goes_into_the_stats_only_once_known() -> None:
    clock = FakeClock()
    meter = TickCpu(clock)
    values: dict[str, float] = {}
    meter.add_to(values)
    assert values == {}
    meter.tick()
    clock.now_s = 0.003
    meter.tick()
    meter.add_to(values)
    assert abs(values[STAT_NAME] - 3.0) < 1e-9
