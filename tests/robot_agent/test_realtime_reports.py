"""robot_agent.node.RealtimeReports: when a real-time agent reports (every tick asks, none must flood)."""

from __future__ import annotations

import pytest

from protocol.errors import FieldError
from robot_agent.node import RealtimeReports


def test_a_realtime_agent_reports_on_the_tick_before_each_plan_when_it_handles_every_tick() -> None:
    reports = RealtimeReports(every=5)
    assert [s for s in range(20) if reports.due(s)] == [0, 4, 9, 14, 19]


def test_a_realtime_agent_that_skips_ticks_reports_on_the_first_it_handles_of_each_period() -> None:
    reports = RealtimeReports(every=5)
    handled = [0, 2, 5, 6, 8, 11, 17, 18, 19, 31]  # 9, 14, 24 and 29 were skipped
    assert [s for s in handled if reports.due(s)] == [0, 5, 11, 17, 19, 31]


def test_realtime_reports_come_at_the_coordinators_default_rate() -> None:
    assert RealtimeReports.at_rate(100.0, control_period_s=0.002).every == 5
    assert RealtimeReports.at_rate(1000.0, control_period_s=0.002).every == 1  # at most once a tick
    with pytest.raises(FieldError, match="every"):
        RealtimeReports(every=0)
