"""The start-up roll call: ready or gone starts the run, an alive participant is waited for, an absent one
only for a grace counted from the start-up's last change."""

from __future__ import annotations

import pytest

from protocol.errors import FieldError
from simulator.startup import StartupWait


def test_a_vanished_robot_does_not_hold_the_start_back() -> None:
    wait = StartupWait(grace_s=60.0, now_s=0.0)
    roll = wait.roll(["r1", "r2", "r3"], ready={"r1", "r3"}, alive={"r1", "r3"}, gone={"r2"}, now_s=1.0)
    assert roll.go
    assert roll.ready == ("r1", "r3") and roll.gone == ("r2",)


def test_an_alive_participant_that_has_not_asked_is_waited_for_however_long() -> None:
    wait = StartupWait(grace_s=1.0, now_s=0.0)
    roll = wait.roll(["r1", "r2"], ready={"r1"}, alive={"r1", "r2"}, gone=set(), now_s=1000.0)
    assert not roll.go and roll.waiting == ("r2",)


def test_an_absent_participant_is_waited_for_one_grace_after_the_last_change() -> None:
    wait = StartupWait(grace_s=10.0, now_s=0.0)
    expected = ["coordinator", "r1", "r2"]
    assert not wait.roll(expected, set(), set(), set(), now_s=0.0).go
    # the start-up keeps moving: r1 appears at 8 s, asks at 15 s: the grace starts again each time
    assert not wait.roll(expected, set(), {"r1"}, set(), now_s=8.0).go
    assert not wait.roll(expected, {"r1"}, {"r1"}, set(), now_s=15.0).go
    assert not wait.roll(expected, {"r1"}, {"r1"}, set(), now_s=24.9).go
    roll = wait.roll(expected, {"r1"}, {"r1"}, set(), now_s=25.0)
    assert roll.go and roll.absent == ("coordinator", "r2")


def test_a_robot_that_asked_and_then_vanished_is_gone() -> None:
    roll = StartupWait(60.0, 0.0).roll(["r1"], ready={"r1"}, alive=set(), gone={"r1"}, now_s=0.0)
    assert roll.go and roll.gone == ("r1",)


def test_a_negative_grace_is_refused() -> None:
    with pytest.raises(FieldError, match="startup_grace_s"):
        StartupWait(-1.0, 0.0)
