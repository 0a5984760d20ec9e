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
    meter.tick(10)
    assert meter.ms_per_tick() is None
    for step in range(11, 15):
        clock.now_s += 0.002
        meter.tick(step)
    assert abs(meter.ms_per_tick() - 2.0) < 1e-9


def test_cpu_per_tick_is_per_control_tick_for_a_process_that_handles_one_in_five() -> None:
    clock = FakeClock()
    meter = TickCpu(clock)
    meter.tick(0)
    for step in (5, 10, 15, 20):
        clock.now_s += 0.004  # what it spent over the five ticks since the last it handled
        meter.tick(step)
    assert abs(meter.ms_per_tick() - 0.8) < 1e-9


def test_cpu_per_tick_goes_into_the_stats_only_once_known() -> None:
    clock = FakeClock()
    meter = TickCpu(clock)
    values: dict[str, float] = {}
    meter.add_to(values)
    assert values == {}
    meter.tick(0)
    clock.now_s = 0.003
    meter.tick(1)
    meter.add_to(values)
    assert abs(values[STAT_NAME] - 3.0) < 1e-9
