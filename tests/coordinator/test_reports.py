"""coordinator.reports: which robot reports a coordinator tick is planned with."""

from __future__ import annotations

import dataclasses

import pytest

from coordinator.reports import RealtimePlans, ReportBook
from protocol.messages import AgentStatus

from helpers.messages_examples import EXAMPLES

BASE: AgentStatus = EXAMPLES["agent_status"]  # type: ignore[assignment]


def _status(robot_id: str, step: int) -> AgentStatus:
    return dataclasses.replace(BASE, robot_id=robot_id, step=step)


def test_a_tick_waits_for_the_report_of_every_robot_it_lists_at_the_step_it_names() -> None:
    book = ReportBook(max_age_steps=50)
    wanted = {"r1": 99, "r2": 97}  # r2 answers every other tick: its last answer before 100 was 97
    book.add(_status("r1", 99))
    book.add(_status("r2", 95))
    assert not book.ready(wanted) and book.missing(wanted) == ("r2",)
    book.add(_status("r2", 97))
    assert book.ready(wanted)
    book.add(_status("r1", 100))  # a newer one is not the one the plan waits for
    selection = book.select(100, wanted)
    assert [(s.robot_id, s.step) for s in selection.reports] == [("r1", 99), ("r2", 97)]
    assert selection.older_used == 0 and selection.missing == ()


def test_a_late_or_unlisted_robot_is_planned_with_its_newest_report_while_it_is_young_enough() -> None:
    book = ReportBook(max_age_steps=50)
    book.listed(90, ("r1", "r2"))
    book.add(_status("r1", 99))
    book.add(_status("r2", 80))  # late: its report of step 99 never came
    book.add(_status("r3", 70))  # listed by no tick
    selection = book.select(100, {"r1": 99, "r2": 99})
    assert [(s.robot_id, s.step) for s in selection.reports] == [("r1", 99), ("r2", 80)]
    assert selection.older_used == 1 and selection.missing == ("r2",)
    book.listed(100, ("r1",))  # r2 dropped from the barrier: still planned for, while its report is fresh
    assert [s.robot_id for s in book.select(120, {"r1": 119}).reports] == ["r1", "r2"]
    assert [s.robot_id for s in book.select(140, {"r1": 139}).reports] == ["r1"]  # r2's (step 80) is too old


def test_a_robot_that_left_is_never_planned_for_again() -> None:
    book = ReportBook(max_age_steps=50)
    book.listed(99, ("r1",))
    book.add(_status("r1", 98))
    book.left("r1")
    assert book.select(100, {}).reports == ()


def test_reports_no_later_tick_needs_are_forgotten_but_each_robots_newest_is_kept() -> None:
    book = ReportBook(max_age_steps=50)
    for step in range(90, 100):
        book.add(_status("r1", step))
    book.select(100, {"r1": 98})
    assert not book.has("r1", 97) and book.has("r1", 98) and book.has("r1", 99)


def test_in_real_time_each_robot_is_planned_with_its_newest_report_without_waiting() -> None:
    book = ReportBook(max_age_steps=50)
    book.listed(100, ("r1", "r2", "r3", "r4"))
    for step in (90, 94, 97):
        book.add(_status("r1", step))  # it skipped tick 99 and reported at 97: its newest, still fresh
    book.add(_status("r2", 101))  # it handled a tick newer than the coordinator's: still its newest
    book.add(_status("r3", 94))  # its report of this period did not come: planned with, counted stale
    book.add(_status("r4", 20))  # too old to plan with
    selection = book.newest(100, ("r1", "r2", "r3", "r4"), stale_after=5)
    assert [(s.robot_id, s.step) for s in selection.reports] == [("r1", 97), ("r2", 101), ("r3", 94)]
    assert selection.older_used == 1 and selection.missing == ("r4",)
    assert not book.has("r1", 94) and book.has("r1", 97)  # only each robot's newest is kept


def test_in_real_time_a_robot_that_left_is_not_planned_for() -> None:
    book = ReportBook(max_age_steps=50)
    book.listed(99, ("r1", "r2"))
    book.add(_status("r1", 99))
    book.add(_status("r2", 99))
    book.left("r2")
    assert [s.robot_id for s in book.newest(100, ("r1",), stale_after=5).reports] == ["r1"]


def test_real_time_plans_come_once_per_period_at_the_newest_tick() -> None:
    plans = RealtimePlans(decimation=5)
    seen = [0, 1, 2, 3, 4, 5, 6, 9, 10, 23, 24, 25]  # the coordinator fell behind between 10 and 23
    planned = []
    for step in seen:
        if plans.due(step):
            planned.append((step, plans.planned(step)))
    assert planned == [(0, 5), (5, 5), (10, 5), (23, 13), (25, 2)]
    assert plans.skipped == 1  # the period of ticks 15-19 had no plan; 20-24's was made at 23


def test_real_time_plans_need_a_decimation_of_at_least_one() -> None:
    with pytest.raises(ValueError, match="decimation must be >= 1"):
        RealtimePlans(decimation=0)
