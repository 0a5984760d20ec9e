"""The registry of robot kinds: one entry per kind, whose figures are what its own controller and
description say, and the rate each decides at."""

from __future__ import annotations

import dataclasses
import math

import pytest

from protocol.errors import FieldError
from protocol.robot_kind import Kind
from robot_agent.a1.controller import A1Controller
from robot_agent.a1.description import DEFAULT_PARAMS as A1_PARAMS
from robot_agent.behaviour import decides_at, next_decision
from robot_agent.kinds import KIND_NAMES, KINDS, kind_figures, robot_kind
from robot_agent.pusher.control import PusherController
from robot_agent.pusher.description import DEFAULT_PARAMS as PUSHER_PARAMS

FOOTPRINT = (-0.4, 0.4, -0.3, 0.3)


def test_every_kind_of_the_enum_has_one_entry_named_by_it() -> None:
    assert set(KINDS) == set(Kind)
    assert all(entry.name == kind for kind, entry in KINDS.items())
    assert KIND_NAMES == ("pusher", "a1")


def test_the_a1_offers_the_push_limit_its_controller_reports_when_it_starts() -> None:
    assert kind_figures("a1").push_limit_n == pytest.approx(A1Controller(FOOTPRINT).force_limit_n)


def test_the_pusher_offers_the_push_limit_its_controller_reports() -> None:
    assert kind_figures("pusher").push_limit_n == PusherController(FOOTPRINT).push_limit_n


def test_a_kind_is_as_long_as_twice_its_plates_reach_and_the_pusher_as_wide_as_its_body() -> None:
    assert kind_figures("a1").length_m == pytest.approx(2 * A1_PARAMS.plate_reach_m)
    assert kind_figures("pusher").length_m == pytest.approx(2 * PUSHER_PARAMS.plate_reach_m)
    assert kind_figures("pusher").width_m == pytest.approx(2 * PUSHER_PARAMS.half_width_m)


def test_an_unknown_kind_is_refused_listing_the_valid_ones() -> None:
    with pytest.raises(FieldError, match=r"robot: unknown robot kind 'b2' \(valid: pusher, a1\)"):
        robot_kind("b2")


def test_the_a1_and_the_pusher_decide_every_other_tick() -> None:
    assert robot_kind("a1").control_every(0.002) == 2
    assert robot_kind("pusher").control_every(0.002) == 2
    assert robot_kind("a1").control_every(0.01) == 1  # a slow clock: at least every tick


def test_robots_of_a_kind_answer_the_same_ticks_whenever_each_joined_right_after_each_plan() -> None:
    def answers(first: int, every: int, until: int) -> list[int]:
        steps = [first]
        while steps[-1] < until:
            steps.append(next_decision(steps[-1], every))
        return steps

    assert answers(0, 5, 30) == [0, 1, 6, 11, 16, 21, 26, 31]  # the coordinator plans at 0, 5, 10, ...
    assert answers(13, 5, 30)[1:] == [16, 21, 26, 31]  # one spawned mid-run falls in step with the others
    assert answers(0, 2, 9) == [0, 1, 3, 5, 7, 9] and answers(4, 2, 9) == [4, 5, 7, 9]
    assert answers(7, 1, 10) == [7, 8, 9, 10]


def test_a_loop_that_steps_the_world_itself_decides_at_the_ticks_an_agent_would_answer() -> None:
    for first, every in ((0, 2), (0, 5), (13, 5), (4, 2), (7, 1)):
        answers = [first]
        while answers[-1] < 60:
            answers.append(next_decision(answers[-1], every))
        assert [s for s in range(61) if decides_at(s, first, every)] == [a for a in answers if a <= 60]


def test_a_kind_with_a_control_rate_that_is_not_a_positive_number_is_refused() -> None:
    a1 = robot_kind("a1")
    for rate in (0.0, -250.0, math.nan):
        with pytest.raises(FieldError, match=r"control_rate_hz: must be a finite number > 0"):
            dataclasses.replace(a1, control_rate_hz=rate)
