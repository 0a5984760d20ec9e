"""The lockstep barrier's bookkeeping: who is waited for, deadlines, drops."""

from __future__ import annotations

from simulator.barrier import Barrier, TickDeadline, readmissible, reports_due


def _barrier(*members: str, max_misses: int = 3) -> Barrier:
    barrier = Barrier(max_misses=max_misses)
    for m in members:
        barrier.admit(m)
    return barrier


def test_tick_completes_when_every_member_answered_it() -> None:
    barrier = _barrier("r1", "coordinator")
    barrier.open(7)
    assert barrier.answer("r1", 7)
    assert not barrier.complete
    assert barrier.answer("coordinator", 7)
    assert barrier.complete


def test_answer_to_another_step_does_not_count() -> None:
    barrier = _barrier("r1")
    barrier.open(7)
    assert not barrier.answer("r1", 6)
    assert not barrier.answer("r1", 8)
    assert barrier.waiting == {"r1"}


def test_non_member_answer_does_not_count() -> None:
    barrier = _barrier("r1")
    barrier.open(0)
    assert not barrier.answer("intruder", 0)


def test_member_is_dropped_after_max_consecutive_misses() -> None:
    barrier = _barrier("r1", "r2", max_misses=2)
    barrier.open(0)
    barrier.answer("r2", 0)
    assert barrier.expire() == (["r1"], [])
    barrier.open(1)
    barrier.answer("r2", 1)
    assert barrier.expire() == (["r1"], ["r1"])
    assert "r1" not in barrier.members and "r1" in barrier.dropped
    assert barrier.missed_deadlines == 2


def test_answering_resets_the_consecutive_miss_count() -> None:
    barrier = _barrier("r1", max_misses=2)
    for step, answers in enumerate([False, True, False, True]):
        barrier.open(step)
        if answers:
            barrier.answer("r1", step)
        barrier.expire()
    assert "r1" in barrier.members


def test_dropped_member_is_not_waited_for() -> None:
    barrier = _barrier("r1", "r2")
    barrier.drop("r1", "liveliness token gone")
    barrier.open(3)
    assert barrier.waiting == {"r2"}
    assert barrier.dropped == {"r1": "liveliness token gone"}


def test_dropping_mid_tick_can_complete_it() -> None:
    barrier = _barrier("r1", "r2")
    barrier.open(0)
    barrier.answer("r2", 0)
    barrier.drop("r1", "killed")
    assert barrier.complete


def test_member_that_names_its_next_tick_is_not_waited_for_before_it() -> None:
    barrier = _barrier("r1", "coordinator")
    barrier.open(10)
    barrier.answer("r1", 10)
    barrier.answer("coordinator", 10, next_step=15)
    for step in range(11, 15):
        barrier.open(step)
        assert barrier.waiting == {"r1"}
        barrier.answer("r1", step)
    barrier.open(15)
    assert barrier.waiting == {"r1", "coordinator"}


def test_member_readmitted_is_waited_for_at_once() -> None:
    barrier = _barrier("coordinator")
    barrier.open(10)
    barrier.answer("coordinator", 10, next_step=15)
    barrier.drop("coordinator", "liveliness token gone")
    barrier.admit("coordinator")
    barrier.open(11)
    assert barrier.waiting == {"coordinator"}


def test_a_dropped_participant_is_readmitted_by_an_answer_in_the_window_not_older_nor_future() -> None:
    assert readmissible(100, 100, 50) and readmissible(50, 100, 50)
    assert not readmissible(49, 100, 50)
    assert not readmissible(101, 100, 50)


def test_robots_report_on_the_tick_before_a_planners_next_answer() -> None:
    barrier = _barrier("r1", "r2", "coordinator")
    robots = {"r1", "r2"}
    due = []
    for step in range(16):
        barrier.open(step)
        planners = barrier.answers_after(step, exclude=robots)
        if reports_due(step, barrier.next_answer("r1", step), 100, planners):
            due.append(step)
        for member in robots:
            barrier.answer(member, step)
        if step % 5 == 0:  # plans every fifth tick, from the reports of the tick before
            assert barrier.answer("coordinator", step, next_step=step + 5)
    assert due == [0, 4, 9, 14]  # 0: the paces are not known before the first answers


def test_a_robot_answering_every_other_tick_reports_at_its_last_answer_before_each_plan() -> None:
    barrier = _barrier("r1", "coordinator")
    asked = []
    for step in range(21):
        barrier.open(step)
        if "r1" in barrier.waiting:
            if reports_due(step, barrier.next_answer("r1", step), 100, barrier.answers_after(step, {"r1"})):
                asked.append(step)
            barrier.answer("r1", step, next_step=step + 1 if step == 0 else step + 2)
        if step % 5 == 0:
            barrier.answer("coordinator", step, next_step=step + 5)
    # answers at 0, 1, 3, 5, ...: the plans at 5, 10, 15, 20 read the reports of 3, 9, 13, 19
    assert asked == [0, 3, 9, 13, 19]


def test_a_planner_answering_every_tick_has_reports_every_tick() -> None:
    barrier = _barrier("r1", "coordinator")
    barrier.open(3)
    barrier.answer("coordinator", 3)
    assert barrier.answers_after(3, exclude={"r1"}) == [4]
    barrier.open(4)
    assert barrier.answers_after(4, exclude={"r1"}) == [5]  # due now; its last answer named the next tick
    assert reports_due(4, 5, 100, barrier.answers_after(4, exclude={"r1"}))


def test_without_a_planner_due_robots_report_once_every_few_ticks_for_observers() -> None:
    assert [step for step in range(12) if reports_due(step, step + 1, 5, [])] == [4, 9]
    assert [step for step in range(12) if reports_due(step, step + 1, 5, [20])] == [4, 9]
    assert all(reports_due(step, step + 1, 1, []) for step in range(5))  # a slow clock: every tick
    # a robot answering every third tick reports at its last answer before each sample
    assert [step for step in range(0, 12, 3) if reports_due(step, step + 3, 5, [])] == [3, 9]


def test_a_planner_or_a_robot_that_has_not_answered_yet_has_reports_every_tick() -> None:
    barrier = _barrier("r1", "coordinator")
    assert barrier.answers_after(7, exclude={"r1"}) == [None]
    assert all(reports_due(s, s + 1, 5, barrier.answers_after(s, exclude={"r1"})) for s in range(6))
    assert barrier.next_answer("r1", 7) is None
    assert all(reports_due(step, None, 5, []) for step in range(6))


def test_a_tick_deadline_runs_from_the_newest_word_that_a_participant_is_still_working() -> None:
    deadline = TickDeadline(opened_s=100.0, deadline_s=2.0, max_working_s=60.0)
    assert deadline.ends_s == 102.0
    deadline.working(101.5)
    deadline.working(101.0)  # words that overtook each other: the newest counts
    assert deadline.ends_s == 103.5
    deadline.working(130.0)
    assert deadline.ends_s == 132.0


def test_a_participant_that_keeps_saying_it_works_is_waited_for_no_longer_than_the_bound() -> None:
    deadline = TickDeadline(opened_s=100.0, deadline_s=2.0, max_working_s=60.0)
    deadline.working(159.5)
    assert deadline.ends_s == 160.0
