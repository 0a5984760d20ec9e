"""The adaptive law's estimates in closed loop: what steady pushing makes identifiable converges.

In-process (pushers, the simulator's world, the planner): the sliding force mu m g, loads included, is learnt
while the team pushes a box it was not tuned for. (The mass, excited only where the path accelerates, is
checked in the ideal plant: test_adaptive.)
"""

from __future__ import annotations

import pytest

from coordinator.planner import PlannerConfig
from protocol.scenario import parse_scenario

from helpers.closed_loop import run_closed_loop

pytestmark = pytest.mark.slow

GRAVITY = 9.81

# a 6 kg box with its COM off centre, reference point on its back face, a 2 kg load at 7 s, mu 0.45
BOX = {
    "name": "unseen_box",
    "duration": 14.0,
    "seed": 0,
    "object": {"shape": "box", "size": [0.7, 0.5, 0.3], "mass": 6.0, "com_offset": [0.12, -0.08],
               "reference_point": [-0.35, 0.05], "initial_pose": [0.0, 0.0, 0.0]},
    "terrain": [{"friction": 0.45, "region": [-20.0, 20.0, -20.0, 20.0]}],
    "trajectory": {"kind": "waypoints", "points": [[0.0, 0.0, 0.0], [0.7, 0.05, 0.1], [1.4, 0.1, 0.15]],
                   "times": [1.0, 7.0, 13.0], "yaw": "given"},
    "robot": [{"id": "r1", "face": "-x", "offset": -0.15, "start": [-1.2, -0.25, 0.0], "join_at": 0.0},
              {"id": "r2", "face": "-x", "offset": 0.15, "start": [-1.2, 0.25, 0.0], "join_at": 0.0}],
    "event": [{"at": 7.0, "kind": "drop_load", "mass": 2.0, "position": [0.1, 0.05]}],
}  # fmt: skip


def test_sliding_force_estimate_converges_within_a_quarter_of_the_truth_while_pushing() -> None:
    run = run_closed_loop(parse_scenario(BOX), PlannerConfig())
    by_time = {round(log.sim_time_s, 2): log for log in run.logs}
    before_drop = 0.45 * 6.0 * GRAVITY
    after_drop = 0.45 * 8.0 * GRAVITY
    assert abs(by_time[6.9].psi_hat[0] - before_drop) < 0.25 * before_drop
    assert abs(run.logs[-1].psi_hat[0] - after_drop) < 0.25 * after_drop
    assert run.final_errors()[0] < 0.05


# the same box, its target 0.25 m ahead within a second: the robots reach it as it rests far short, and it
# has to be broken away from static friction and brought to rest at the target with no face behind it to
# pull it back
SHORT = {**BOX, "name": "left_short", "duration": 16.0, "event": [],
         "trajectory": {"kind": "line", "points": [[0.0, 0.0, 0.0], [0.25, 0.0, 0.0]], "times": [1.0, 2.0],
                        "yaw": "given"}}  # fmt: skip


def test_a_box_at_rest_short_of_its_target_is_pushed_there_and_comes_to_rest_on_it() -> None:
    run = run_closed_loop(parse_scenario(SHORT), PlannerConfig())
    ahead = [run.pose[i][0] - 0.25 for i in range(len(run.t)) if run.t[i] > 2.0]
    assert max(ahead) < 0.02  # no overshoot the robots on -x could not undo
    position, yaw = run.final_errors()
    assert position < 0.015 and yaw < 0.03


# a 13 kg box with its COM 0.13 m off its centroid, four pushers on -x along a straight 1.3 m: the sliding
# force's moment, off by the COM the law does not know yet, turns the box when it breaks away, and a turned
# box pushed on drifts across the path, which no push from -x gives back
OFF_CENTRE = {
    "name": "heavy_off_centre",
    "duration": 18.0,
    "seed": 0,
    "object": {"shape": "box", "size": [0.74, 0.86, 0.27], "mass": 13.0, "com_offset": [0.07, 0.11],
               "reference_point": [-0.13, -0.34], "initial_pose": [0.0, 0.0, 0.0]},
    "terrain": [{"friction": 0.6, "region": [-20.0, 20.0, -20.0, 20.0]}],
    "trajectory": {"kind": "line", "points": [[0.0, 0.0, 0.0], [1.3, 0.0, 0.0]], "times": [1.0, 15.0],
                   "yaw": "given"},
    "robot": [{"id": f"r{i + 1}", "face": "-x", "offset": offset, "start": [-1.0, 0.34 + offset, 0.0],
               "join_at": 0.0} for i, offset in enumerate((-0.33, -0.11, 0.11, 0.33))],
}  # fmt: skip


def test_a_box_whose_com_is_off_its_centroid_is_held_to_its_heading_and_so_to_its_path() -> None:
    run = run_closed_loop(parse_scenario(OFF_CENTRE), PlannerConfig())
    assert max(abs(pose[2]) for pose in run.pose) < 0.08  # the yaw the moment's error leaves (K_D's yaw)
    assert run.final_errors()[0] < 0.05  # and so the drift across
