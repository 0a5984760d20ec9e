"""coordinator.faces: when a robot changes face, which robot, to which face (pure, hand-made teams)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from coordinator.faces import FaceChanger, FaceRules, Member, blocked_faces
from coordinator.placement import Spacing
from coordinator.slots import EDGE_MARGIN_M, ROBOT_SPACING_M, SIDE_CLEARANCE_M
from protocol.obstacles import Obstacle, ObstacleShape

FOOTPRINT = (-0.45, 0.45, -0.3, 0.3)
SPACING = Spacing(ROBOT_SPACING_M, SIDE_CLEARANCE_M, EDGE_MARGIN_M)
RULES = FaceRules()
DT = 0.01
STILL = lambda t0, t1: np.zeros((0, 2))  # noqa: E731
"""a path that holds still from now on"""
ALONG_X = lambda t0, t1: np.array([[1.0, 0.0]])  # noqa: E731
"""a path that goes on along the object's +x"""
SIDEWAYS = np.array([0.0, 60.0, 0.0])
"""a residual force the -x face cannot give: +y, N"""
BEHIND_IN_Y = np.array([0.0, -0.1])
"""the object 0.1 m short of its desired position along +y"""
NONE: frozenset[str] = frozenset()
"""no face blocked"""


def _team(*faces: str, force_n: float = 0.0) -> list[Member]:
    return [
        Member(f"r{i + 1}", f, 0.2 * (i % 2) - 0.1, True, force_n, 36.0, 0.18) for i, f in enumerate(faces)
    ]


def _run(changer: FaceChanger, seconds: float, residual, error, team, ahead=STILL, t0=0.0, blocked=NONE,
         at_goal=False):  # fmt: skip
    """Ticks of the rule from ``t0``; every change made, with its time."""
    made = []
    undone = np.asarray(residual, float)  # asked, and all of it undone: nobody can push that way
    for k in range(round(seconds / DT)):
        error_body = np.asarray(error, float)
        made += changer.update(t0 + k * DT, undone, undone, error_body, team, ahead, blocked, at_goal)
    return made


def test_a_residual_the_object_does_not_lag_along_moves_nobody() -> None:
    changer = FaceChanger(RULES, FOOTPRINT, SPACING)
    assert _run(changer, 10.0, SIDEWAYS, [0.0, 0.0], _team("-x", "-x")) == []
    assert _run(changer, 10.0, [0.0, 2.0, 0.0], BEHIND_IN_Y, _team("-x", "-x")) == []  # under residual_n


def test_a_lasting_sideways_residual_at_rest_sends_robots_to_the_face_that_pushes_that_way() -> None:
    changer = FaceChanger(RULES, FOOTPRINT, SPACING)
    assert _run(changer, RULES.persist_s - 0.05, SIDEWAYS, BEHIND_IN_Y, _team("-x", "-x")) == []
    changes = _run(changer, 0.1, SIDEWAYS, BEHIND_IN_Y, _team("-x", "-x"), t0=RULES.persist_s - 0.05)
    assert len(changes) == 1 and changes[0].from_face == "-x" and changes[0].place.face == "-y"


def test_as_many_robots_go_as_the_residual_needs_and_they_set_off_apart() -> None:
    changer = FaceChanger(RULES, FOOTPRINT, SPACING)
    team = _team("-x", "-x", "-x", "-x")
    changes = _run(changer, 8.0, [0.0, 80.0, 0.0], BEHIND_IN_Y, team)
    # 1.2 x 80 N at 36 N each: three robots, each placed apart on -y, leaving stagger_s apart
    assert [c.place.face for c in changes] == ["-y"] * 3
    assert len({c.robot_id for c in changes}) == 3 and len({c.place.offset_m for c in changes}) == 3
    times = [c.sim_time_s for c in changes]
    assert np.allclose(np.diff(times), RULES.stagger_s)


def test_no_robot_leaves_a_face_the_path_still_needs_nor_goes_to_one_it_does_not() -> None:
    changer = FaceChanger(RULES, FOOTPRINT, SPACING)
    assert _run(changer, 10.0, SIDEWAYS, BEHIND_IN_Y, _team("-x", "-x"), ahead=ALONG_X) == []
    # a robot on +y (pushing -y) while the path goes on along +x: its face is of no use, the other one is
    team = _team("-x", "+y")
    changes = _run(changer, 10.0, SIDEWAYS, BEHIND_IN_Y, team, ahead=lambda t0, t1: np.array([[0.6, 0.8]]))
    assert [(c.robot_id, c.from_face, c.place.face) for c in changes[:1]] == [("r2", "+y", "-y")]


def test_at_rest_a_side_push_short_of_the_breakaway_calls_another_robot_however_little_is_missing() -> None:
    """One robot on +y at its limit cannot break the object away toward -y: a third of the asked force is
    missing, and static friction holds the object whatever the rest gives. At rest that calls a robot to
    +y; while the path moves on, the same share is a side part of a push the team gives, and calls nobody."""
    team = [Member("r1", "-x", -0.1, True, 20.0, 36.0, 0.18), Member("r2", "-x", 0.1, True, 20.0, 36.0, 0.18),
            Member("r3", "+y", 0.0, True, 36.0, 36.0, 0.18)]  # fmt: skip
    asked, undone = np.array([40.0, -54.0, 0.0]), np.array([0.0, -18.0, 0.0])
    short_in_y = np.array([0.0, 0.05])

    def changes(ahead) -> list:
        changer = FaceChanger(RULES, FOOTPRINT, SPACING)
        return [c for k in range(300) for c in changer.update(k * DT, asked, undone, short_in_y, team, ahead)]

    moved = changes(STILL)
    assert moved and moved[0].place.face == "+y" and moved[0].from_face == "-x"
    assert changes(ALONG_X) == []


def test_at_rest_robots_go_to_the_face_that_moves_the_object_where_it_must_go_of_those_the_residual_allows(
) -> None:
    # random course 18 at rest: 0.026 m past the goal and 0.050 m beside it, both pushers on -x; the law asks
    # the breakaway force in full against the overshoot (a pull) and 0.89 of it across
    team = _team("-x", "-x")
    residual, error = [-36.0, -34.5, 0.0], [0.026, 0.050]
    changes = _run(FaceChanger(RULES, FOOTPRINT, SPACING), 8.0, residual, error, team)
    assert {c.place.face for c in changes} == {"+y"}  # +x leans nearer the residual; +y closes the error
    # while the path moves (where both faces are of use) the residual alone decides
    changes = _run(FaceChanger(RULES, FOOTPRINT, SPACING), 8.0, residual, error, team,
                   ahead=lambda t0, t1: np.array([[-0.7, -0.7]]))  # fmt: skip
    assert {c.place.face for c in changes} == {"+x"}
    # a face the residual does not point to within max_angle_rad is not taken, whatever the error says
    changes = _run(FaceChanger(RULES, FOOTPRINT, SPACING), 8.0, [-36.0, 0.0, 0.0], [0.04, 0.05], team)
    assert {c.place.face for c in changes} == {"+x"}


def test_a_robot_whose_face_mates_cannot_take_over_its_push_stays() -> None:
    changer = FaceChanger(RULES, FOOTPRINT, SPACING)
    busy = [Member("r1", "-x", -0.1, True, 30.0, 36.0, 0.18), Member("r2", "-x", 0.1, True, 30.0, 36.0, 0.18)]
    # the path goes on along the robots' push (their face is of use) and each gives 30 of its 36 N
    ahead = lambda t0, t1: np.array([[1.0, 0.0], [0.6, 0.8]])  # noqa: E731
    assert _run(changer, 10.0, SIDEWAYS, BEHIND_IN_Y, busy, ahead=ahead) == []


def test_while_the_path_moves_a_robot_giving_a_side_push_stays_though_the_path_has_no_use_for_its_face(
) -> None:
    # random pusher scenario 14: three on -x, one on -y giving 4 N; 8 N of -y is missing in the path's last
    # 10 s, with the object 0.035 m to +y
    team = [*_team("-x", "-x", "-x", force_n=24.0), Member("r4", "-y", 0.0, True, 4.0, 36.0, 0.18)]
    asked, missing = np.array([80.0, -8.0, 0.0]), np.array([0.0, -8.0, 0.0])
    changer = FaceChanger(RULES, FOOTPRINT, SPACING)
    made = []
    for k in range(round(8.0 / DT)):
        made += changer.update(k * DT, asked, missing, np.array([0.0, 0.035]), team, ALONG_X, rest_in_s=8.5)
    assert made == []
    # giving nothing, it may go
    team[3] = replace(team[3], force_n=0.0)
    changer = FaceChanger(RULES, FOOTPRINT, SPACING)
    for k in range(round(8.0 / DT)):
        made += changer.update(k * DT, asked, missing, np.array([0.0, 0.035]), team, ALONG_X, rest_in_s=8.5)
    assert [(c.robot_id, c.place.face) for c in made] == [("r4", "+y")]


def test_the_next_change_waits_for_every_robot_of_the_last_to_arrive_and_a_dwell() -> None:
    changer = FaceChanger(RULES, FOOTPRINT, SPACING)
    team = _team("-x", "-x", "-x")
    first = _run(changer, 2.0, SIDEWAYS, BEHIND_IN_Y, team)
    second = _run(changer, 20.0, SIDEWAYS, BEHIND_IN_Y, team, t0=2.0)  # 1.2 x 60 N: two robots of 36 N
    assert len(first) == 1 and len(second) == 1
    changer.arrived(first[0].robot_id, 21.0)
    assert _run(changer, 1.0, SIDEWAYS, BEHIND_IN_Y, team, t0=21.0) == []  # one is still on its way
    changer.arrived(second[0].robot_id, 22.0)
    assert changer.in_transit == {}
    assert _run(changer, RULES.dwell_s - 0.1, SIDEWAYS, BEHIND_IN_Y, team, t0=22.0) == []
    assert _run(changer, 1.0, SIDEWAYS, BEHIND_IN_Y, team, t0=22.0 + RULES.dwell_s) != []


def test_a_robot_that_never_gets_to_its_new_face_holds_back_the_next_change_only_so_long() -> None:
    rules = FaceRules(given_up_s=12.0)
    changer = FaceChanger(rules, FOOTPRINT, SPACING)
    team = _team("-x", "-x", "-x", "-x")
    first = _run(changer, 2.0, SIDEWAYS, BEHIND_IN_Y, team)
    assert len(first) == 1
    stuck, departed = first[0].robot_id, first[0].sim_time_s
    # as the planner reports it: placed on -y, and not pushing there (stuck on its way)
    team = [replace(m, face="-y", pushing=False) if m.robot_id == stuck else m for m in team]
    for change in _run(changer, 5.0, SIDEWAYS, BEHIND_IN_Y, team, t0=2.0):  # its face mate, stagger_s later
        changer.arrived(change.robot_id, 7.0)
        team = [replace(m, face="-y") if m.robot_id == change.robot_id else m for m in team]
    until = departed + rules.given_up_s
    assert _run(changer, until - 7.0 - 0.05, SIDEWAYS, BEHIND_IN_Y, team, t0=7.0) == []  # it waits for it
    assert changer.given_up == []
    again = _run(changer, rules.dwell_s + rules.persist_s + 0.2, SIDEWAYS, BEHIND_IN_Y, team, t0=until - 0.05)
    assert [c.robot_id for c in changer.given_up] == [stuck]
    assert again and stuck not in {c.robot_id for c in again}


def test_a_full_face_takes_nobody() -> None:
    narrow = (-0.45, 0.45, -0.1, 0.1)  # -y is 0.9 m long, and three robots already stand on it
    team = [Member("r1", "-x", 0.0, True, 0.0, 36.0, 0.18)]
    team += [Member(f"r{i + 2}", "-y", d, True, 36.0, 36.0, 0.18) for i, d in enumerate((-0.25, 0.0, 0.25))]
    changer = FaceChanger(RULES, narrow, SPACING)
    assert _run(changer, 5.0, SIDEWAYS, BEHIND_IN_Y, team) == []


@pytest.mark.parametrize("name", ["residual_n", "persist_s", "stagger_s"])
def test_rules_refuse_a_negative_or_nan_value(name: str) -> None:
    with pytest.raises(ValueError, match=name):
        FaceRules(**{name: -1.0})
    with pytest.raises(ValueError, match=name):
        FaceRules(**{name: float("nan")})


def test_no_change_starts_too_late_to_end_before_the_run_does() -> None:
    changer = FaceChanger(RULES, FOOTPRINT, SPACING, run_end_s=RULES.transit_s + 1.0)
    assert _run(changer, 5.0, SIDEWAYS, BEHIND_IN_Y, _team("-x", "-x"), t0=1.5) == []


def test_a_change_whose_last_robot_could_not_arrive_before_the_run_ends_does_not_start() -> None:
    # 80 N across takes three robots, the last setting off 2 x stagger_s after the first: the change, due at
    # persist_s, ends at persist_s + 2 stagger_s + transit_s
    ends_at = RULES.persist_s + 2 * RULES.stagger_s + RULES.transit_s
    team = _team("-x", "-x", "-x", "-x")
    late = FaceChanger(RULES, FOOTPRINT, SPACING, run_end_s=ends_at - 0.1)
    assert _run(late, 8.0, [0.0, 80.0, 0.0], BEHIND_IN_Y, team) == []  # one robot alone would have had time
    in_time = FaceChanger(RULES, FOOTPRINT, SPACING, run_end_s=ends_at + 0.1)
    assert len(_run(in_time, 8.0, [0.0, 80.0, 0.0], BEHIND_IN_Y, team)) == 3


def test_no_robot_is_sent_to_a_face_an_obstacle_stands_against() -> None:
    """A wall 0.3 m beside the -y face: a robot there would push from against it, so the sideways residual
    moves nobody (no other face pushes +y); a face the wall stands further off than ``FACE_ROOM_M`` takes
    robots as before."""
    near = (Obstacle(ObstacleShape.BOX, (0.0, -0.8), size=(2.0, 0.4)),)  # its edge 0.3 m below the face
    assert blocked_faces(FOOTPRINT, (0.0, 0.0, 0.0), near) == frozenset({"-y"})
    assert blocked_faces(FOOTPRINT, (0.0, 0.8, 0.0), near) == frozenset()  # 1.1 m off
    assert blocked_faces(FOOTPRINT, (0.0, 0.0, 0.0), ()) == frozenset()
    team, blocked = _team("-x", "-x"), blocked_faces(FOOTPRINT, (0.0, 0.0, 0.0), near)
    held = _run(FaceChanger(RULES, FOOTPRINT, SPACING), 8.0, SIDEWAYS, BEHIND_IN_Y, team, blocked=blocked)
    assert held == []
    changes = _run(FaceChanger(RULES, FOOTPRINT, SPACING), 8.0, SIDEWAYS, BEHIND_IN_Y, team)
    assert changes[0].place.face == "-y"


def test_a_robot_asked_nothing_for_a_moment_still_counts_what_it_gave_while_the_path_goes_on() -> None:
    ahead = lambda t0, t1: np.array([[1.0, 0.0], [0.6, 0.8]])  # noqa: E731
    changer = FaceChanger(RULES, FOOTPRINT, SPACING)
    # each gives 30 of its 36 N along the path, then nothing for a while, as when the law would pull back
    assert _run(changer, 2.0, [0.0, 0.0, 0.0], [0.0, 0.0], _team("-x", "-x", force_n=30.0), ahead=ahead) == []
    idle = _team("-x", "-x", force_n=0.0)
    assert _run(changer, 2.0, SIDEWAYS, BEHIND_IN_Y, idle, ahead=ahead, t0=2.0) == []
    # once they have given nothing for recall_s, the other can take the leaver's 0 N over
    later = _run(changer, RULES.recall_s, SIDEWAYS, BEHIND_IN_Y, idle, ahead=ahead, t0=4.0)
    assert later and {c.place.face for c in later} == {"-y"}


def test_robots_sent_together_to_a_free_face_stand_side_by_side_where_one_at_its_centre_would_block_the_next(
) -> None:  # fmt: skip
    """Three A1s (0.3 m wide, 25.6 N) behind the 1.2 m -x face of a box whose -y face is 0.8 m long: two fit
    on -y, 0.32 m apart, but not beside one at its centre. A push toward +y at rest that needs more than
    one of them sends two, side by side about the centre."""
    footprint = (-0.4, 0.4, -0.6, 0.6)
    team = [Member(f"r{i + 1}", "-x", d, True, 0.0, 25.6, 0.3) for i, d in enumerate((-0.4, 0.0, 0.4))]
    changes = _run(FaceChanger(RULES, footprint, SPACING), 6.0, [0.0, 50.0, 0.0], BEHIND_IN_Y, team)
    assert [c.place.face for c in changes] == ["-y", "-y"]
    offsets = sorted(c.place.offset_m for c in changes)
    np.testing.assert_allclose(offsets, [-0.16, 0.16], atol=1e-9)
    # the first to go (the nearest -y: r1, at -0.4 on -x) takes the end of the row nearest it
    assert changes[0].robot_id == "r1" and changes[0].place.offset_m == offsets[0]


def test_an_object_resting_within_its_goals_tolerance_sends_nobody_round() -> None:
    """4 cm past its goal (of the 5 cm it may be off), the robots behind it on -x: the push back it asks
    is one only robots sent to +x could give, and the task is done."""
    past = np.array([0.04, 0.0])  # q - q_d: 0.04 m past along +x
    back = [-30.0, 0.0, 0.0]
    team = _team("-x", "-x")
    assert _run(FaceChanger(RULES, FOOTPRINT, SPACING), 8.0, back, past, team, at_goal=True) == []
    changes = _run(FaceChanger(RULES, FOOTPRINT, SPACING), 8.0, back, past, team)  # a path's end, no goal
    assert [c.place.face for c in changes] == ["+x"]


def test_in_the_paths_last_moments_an_error_across_it_sends_a_robot_the_others_can_spare() -> None:
    """While the path moves on along +x, 8 N across it of 31 N asked is a side part of a push the team
    gives: nobody moves, until the path comes to rest within ``final_s``; then the error is one the object
    would rest with, and the robot that gives least goes to the face that pushes across."""
    team = [Member("r1", "-x", -0.1, True, 25.0, 36.0, 0.18), Member("r2", "-x", 0.1, True, 5.0, 36.0, 0.18)]
    asked, undone, short_in_y = np.array([30.0, 8.0, 0.0]), np.array([0.0, 8.0, 0.0]), np.array([0.0, -0.05])

    def changes(rest_in_s: float) -> list:
        changer = FaceChanger(RULES, FOOTPRINT, SPACING)
        return [c for k in range(300)
                for c in changer.update(k * DT, asked, undone, short_in_y, team, ALONG_X, NONE, False,
                                        rest_in_s - k * DT)]  # fmt: skip

    assert changes(RULES.final_s + 5.0) == []
    moved = changes(RULES.final_s - 1.0)
    assert [(c.robot_id, c.from_face, c.place.face) for c in moved] == [("r2", "-x", "-y")]
