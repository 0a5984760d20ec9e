"""coordinator.steering: the reference yaw turned toward the path where the team cannot push across (pure)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from coordinator.planner import PlannerConfig
from coordinator.steering import Steering, SteeringRules
from protocol.errors import FieldError
from protocol.scenario import parse_scenario
from protocol.trajectory import TrajectorySample

from helpers.closed_loop import run_closed_loop

DT = 0.01
PUSH = np.array([1.0, 0.0])  # the team pushes along the object's +x (all on -x)


def _run(steering: Steering, error: tuple[float, float], seconds: float, t0: float = 0.0, **kw) -> float:
    """Steps ``steering`` for ``seconds`` at a constant error; the time reached."""
    t = t0
    for _ in range(round(seconds / DT)):
        steering.update(t, DT, np.array(error), kw.get("push", PUSH), kw.get("moving", True))
        t += DT
    return t


def test_an_object_right_of_its_path_is_turned_left_after_the_error_persists() -> None:
    steering = Steering()
    t = _run(steering, (0.0, -0.15), 1.4)
    assert not steering.active and steering.offset_rad == 0.0  # not yet: 1.5 s
    _run(steering, (0.0, -0.15), 10.0, t)
    # settled on the pursuit's aim: atan(0.15 / 0.7), turning the object's push toward +y
    assert steering.active
    assert steering.offset_rad == pytest.approx(math.atan2(0.15, SteeringRules().look_m), abs=1e-3)
    left = Steering()
    _run(left, (0.0, 0.15), 12.0)
    assert left.offset_rad == pytest.approx(-steering.offset_rad, abs=1e-3)


def test_the_turn_is_bounded_and_its_reference_smooth() -> None:
    steering = Steering()
    rates, accels = [], []
    t = 0.0
    for _ in range(1500):
        steering.update(t, DT, np.array([-2.0, -2.0]), PUSH)  # far off: the aim is beyond the bound
        rates.append(steering.rate_rps)
        accels.append(steering.accel_rps2)
        t += DT
    assert abs(steering.offset_rad) <= SteeringRules().max_rad + 1e-9
    assert max(np.abs(np.diff(rates))) < 0.01  # the yaw rate the law is given has no jumps
    assert max(np.abs(accels)) < 0.5
    sample = TrajectorySample(np.zeros(3), np.zeros(3), np.zeros(3))
    reshaped = steering.reshape(sample)
    assert reshaped.q[2] == steering.offset_rad and reshaped.qd[2] == steering.rate_rps
    assert np.all(reshaped.q[:2] == 0.0)


def test_the_object_is_turned_back_once_the_error_across_is_closed() -> None:
    steering = Steering()
    t = _run(steering, (0.0, -0.15), 8.0)
    t = _run(steering, (0.0, 0.0), 20.0, t)
    assert not steering.active and steering.offset_rad == 0.0  # back on the path's own reference


def test_no_steering_where_a_face_change_can_give_the_push_or_once_the_path_holds_still_ahead() -> None:
    blocked = Steering()
    _run(blocked, (0.0, -0.15), 8.0, push=None)
    assert not blocked.active and blocked.offset_rad == 0.0
    arrived = Steering()
    _run(arrived, (0.0, -0.15), 8.0, moving=False)  # at its target along the push: nothing to trade
    assert not arrived.active
    # lagging 0.5 m behind a target that holds still: steered at the target itself
    behind = Steering()
    _run(behind, (-0.5, -0.15), 12.0, moving=False)
    assert behind.offset_rad == pytest.approx(math.atan2(0.15, 0.5), abs=1e-3)


def test_bad_rules_name_the_rule() -> None:
    with pytest.raises(FieldError, match="look_m"):
        SteeringRules(look_m=0.0)


# one pusher behind a 6 kg box that starts 0.15 m right of a straight 2 m path: it cannot push across
ONE_PUSHER = {
    "name": "one_pusher_off_path",
    "duration": 24.0,
    "seed": 0,
    "object": {"shape": "box", "size": [0.7, 0.5, 0.3], "mass": 6.0, "com_offset": [0.05, -0.04],
               "reference_point": [0.0, 0.0], "initial_pose": [0.0, -0.15, 0.0]},
    "terrain": [{"friction": 0.4, "region": [-20.0, 20.0, -20.0, 20.0]}],
    "trajectory": {"kind": "line", "points": [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]], "times": [1.0, 19.0],
                   "yaw": "given"},
    "robot": [{"id": "r1", "face": "-x", "offset": 0.0, "start": [-1.0, -0.15, 0.0], "join_at": 0.0}],
}  # fmt: skip


@pytest.mark.slow
def test_a_lone_pusher_steers_a_box_that_starts_off_its_path_onto_it() -> None:
    scenario = parse_scenario(ONE_PUSHER)
    steered = run_closed_loop(scenario, PlannerConfig())
    position, yaw = steered.final_errors()
    assert position < 0.03 and yaw < 0.05  # one pusher cannot turn a box at rest: the sweeps' tolerance
    assert max(abs(log.steer_rad) for log in steered.logs) > 0.1  # it did turn the box
    unsteered = run_closed_loop(scenario, dataclasses.replace(PlannerConfig(), steering=None))
    assert unsteered.final_errors()[0] > 0.1  # pushing along +x alone leaves it off the path
