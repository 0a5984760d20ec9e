"""``metrics.json``'s values and what a run tells its user about them."""

from __future__ import annotations

from dataclasses import replace

import pytest

from protocol.codec import encode
from protocol.messages import EventKind, WorldEvent
from protocol.obstacles import Obstacle, ObstacleShape
from protocol.scenario import load_scenario
from protocol.trajectory import Trajectory
from quadteam.recording.recorder import Record
from quadteam.report.metrics import RunMetrics, compute_metrics, desired_path, estimate_errors
from quadteam.report.summary import metrics_rows
from scenarios import builtin_path
from simulator.touches import OBJECT_SUBJECT, obstacle_detail, touch_detail

from helpers.messages_examples import EXAMPLES

CLEAN = RunMetrics(
    scenario="test", seed=0, sim_time_s=5.0, wall_time_s=9.0, real_time_factor=0.55, position_rmse_m=0.05,
    yaw_rmse_rad=0.01, final_position_error_m=0.02, final_yaw_error_rad=0.01, max_position_error_m=0.1,
    contact_losses=0, falls=0, missed_deadlines=0, rejected_messages=0,
)  # fmt: skip


def test_a_run_that_kept_lockstep_gets_no_warning() -> None:
    assert CLEAN.lockstep_warning() is None


def test_a_missed_deadline_or_a_late_command_warns_that_the_run_may_not_repeat() -> None:
    for broken in (replace(CLEAN, missed_deadlines=2), replace(CLEAN, late_commands=1)):
        warning = broken.lockstep_warning()
        assert warning is not None and "may not repeat" in warning and "--deadline" in warning
    counted = replace(CLEAN, missed_deadlines=2).lockstep_warning()
    assert counted is not None and counted.startswith("2 missed deadlines and 0 late commands")


def _records(*messages) -> list[Record]:
    return [Record(f"quadteam/{m.KIND}", i, encode(m)) for i, m in enumerate(messages)]


def test_a_face_change_is_counted_with_its_transit_and_is_not_a_contact_loss() -> None:
    """r2 is sent from -x to -y at 2 s, leaves its push and pushes on -y at 5 s (3 s in transit); r1 loses
    contact at 3 s: one contact loss, r1's."""
    scenario = load_scenario(builtin_path("sideways_correction"))
    tick, log, status = EXAMPLES["world_tick"], EXAMPLES["coordinator_log"], EXAMPLES["agent_status"]
    r1, r2 = (replace(status, robot_id=r) for r in ("r1", "r2"))
    messages = [
        replace(tick, step=500, previous_step=499, sim_time_s=1.0),
        replace(r1, step=400), replace(r2, step=400),
        replace(log, sim_time_s=1.0, faces=("-x", "-x")),
        replace(log, sim_time_s=2.0, faces=("-x", "-y")),
        replace(r2, step=1100, mode="approach"),
        replace(r1, step=1500, mode="engage"),
        replace(r2, step=2500, mode="push", face="-x"),
    ]  # fmt: skip
    metrics = compute_metrics(scenario, _records(*messages))
    assert metrics.contact_losses == 1
    assert [(c.robot, c.from_face, c.to_face) for c in metrics.face_changes] == [("r2", "-x", "-y")]
    assert metrics.face_changes[0].at_s == 2.0 and metrics.face_changes[0].transit_s == pytest.approx(3.0)


def test_each_spell_of_steering_by_yaw_is_reported_with_its_largest_turn() -> None:
    scenario = load_scenario(builtin_path("sideways_correction"))
    log = EXAMPLES["coordinator_log"]
    turns = [(1.0, 0.0), (2.0, 0.05), (3.0, 0.2), (4.0, 0.1), (5.0, 0.0), (6.0, -0.08)]
    logs = [replace(log, sim_time_s=t, steer_rad=a) for t, a in turns]
    metrics = compute_metrics(scenario, _records(*logs))
    spells = [(c.start_s, c.end_s, c.peak_rad) for c in metrics.steering]
    assert spells == [(2.0, 5.0, 0.2), (6.0, None, -0.08)]
    assert dict(metrics_rows(metrics))["steering by yaw (spells)"] == "2"


def test_the_settle_time_counts_from_the_path_end_to_the_last_time_the_object_was_off() -> None:
    scenario = load_scenario(builtin_path("sideways_correction"))
    end = Trajectory.from_spec(scenario.trajectory).end_s
    goal = Trajectory.from_spec(scenario.trajectory).sample(end).q
    state = EXAMPLES["object_state"]
    off = [(end - 1.0, 0.10), (end + 1.0, 0.05), (end + 2.0, 0.02), (end + 3.0, 0.01)]
    states = [replace(state, step=round(t / 0.002), sim_time_s=t, pose=(goal[0] - e, goal[1], goal[2]),
                      velocity=(0.0, 0.0, 0.0)) for t, e in off]  # fmt: skip
    metrics = compute_metrics(scenario, _records(*states))
    assert metrics.settle_time_s == pytest.approx(2.0) and metrics.final_speed_mps == 0.0
    never = compute_metrics(scenario, _records(*states[:2]))
    assert never.settle_time_s is None


def test_the_faces_plot_draws_each_robots_face_over_time(tmp_path) -> None:
    from quadteam.recording.runlog import RunLog
    from quadteam.report.plots import plot_faces

    log = EXAMPLES["coordinator_log"]
    run = RunLog(coordinator=[replace(log, sim_time_s=t, faces=faces) for t, faces in
                              ((1.0, ("-x", "-x")), (2.0, ("-x", "-y")), (6.0, ("-x", "-y")))])  # fmt: skip
    path = plot_faces(run, (), tmp_path / "faces.png", "faces")
    assert path.stat().st_size > 10_000


def test_a_body_touch_is_told_apart_by_what_the_robot_was_doing() -> None:
    """r2, sent from -x to -y at 2 s, bumps the box on its way round at 3 s; r1 brushes it while pushing at
    4 s: two touches, one while changing face, each in the summary's table."""
    scenario = load_scenario(builtin_path("sideways_correction"))
    tick, log, status = EXAMPLES["world_tick"], EXAMPLES["coordinator_log"], EXAMPLES["agent_status"]
    r1, r2 = (replace(status, robot_id=r) for r in ("r1", "r2"))
    touched = WorldEvent(step=0, sim_time_s=0.0, kind=EventKind.ROBOT_TOUCHED, subject="r2",
                         detail=touch_detail("chassis"))  # fmt: skip
    messages = [
        replace(tick, step=500, previous_step=499, sim_time_s=1.0),
        replace(r1, step=400, mode="push"), replace(r2, step=400, mode="push"),
        replace(log, sim_time_s=1.0, faces=("-x", "-x")),
        replace(log, sim_time_s=2.0, faces=("-x", "-y")),
        replace(r2, step=1100, mode="approach"),
        replace(touched, step=1500, sim_time_s=3.0),
        replace(touched, step=2000, sim_time_s=4.0, subject="r1", detail=touch_detail("FR_calf")),
    ]  # fmt: skip
    metrics = compute_metrics(scenario, _records(*messages))
    assert [(t.robot, t.at_s, t.mode, t.changing_face, t.part) for t in metrics.touches] == [
        ("r2", 3.0, "approach", True, "chassis"), ("r1", 4.0, "push", False, "FR_calf")]  # fmt: skip
    assert metrics.touches_changing_face == 1
    assert ("body touches (while changing face)", "2 (1)") in metrics_rows(metrics)


def test_obstacle_touches_are_counted_for_the_object_and_for_the_robots() -> None:
    written = load_scenario(builtin_path("sideways_correction"))
    wall = Obstacle(ObstacleShape.BOX, (1.0, -2.0), size=(0.5, 0.5))
    scenario = replace(written, obstacles=(wall, Obstacle(ObstacleShape.CYLINDER, (3.0, -2.0), radius_m=0.2)))
    bump = WorldEvent(step=0, sim_time_s=0.0, kind=EventKind.OBSTACLE_TOUCHED, subject=OBJECT_SUBJECT,
                      detail=obstacle_detail(1, scenario.obstacles[1]))  # fmt: skip
    messages = [replace(bump, step=100, sim_time_s=0.2),
                replace(bump, step=900, sim_time_s=1.8, subject="r2", detail=obstacle_detail(0, wall)),
                replace(bump, step=1000, sim_time_s=2.0)]  # fmt: skip
    metrics = compute_metrics(scenario, _records(*messages))
    assert [(t.who, t.at_s, t.obstacle) for t in metrics.obstacle_touches] == [
        ("object", 0.2, 1), ("r2", 1.8, 0), ("object", 2.0, 1)]  # fmt: skip
    assert ("obstacle touches (object, robots)", "2, 1") in metrics_rows(metrics)
    # a course of no obstacle says nothing of them
    assert not any("obstacle" in label for label, _ in metrics_rows(compute_metrics(written, _records())))


def test_the_path_plot_draws_the_obstacles(tmp_path, monkeypatch) -> None:
    import numpy as np
    from matplotlib.patches import Circle, Polygon

    from quadteam.recording.runlog import RunLog
    from quadteam.report import plots
    from quadteam.report.metrics import TrackingSeries

    wall = Obstacle(ObstacleShape.BOX, (1.0, -2.0), size=(0.5, 0.5), yaw_rad=0.2)
    pillar = Obstacle(ObstacleShape.CYLINDER, (3.0, -2.0), radius_m=0.2)
    scenario = replace(load_scenario(builtin_path("sideways_correction")), obstacles=(wall, pillar))
    drawn = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: drawn.append(fig) or path)
    q = np.zeros((3, 3))
    plots.plot_path(scenario, RunLog(), TrackingSeries(np.arange(3.0), q, q), tmp_path / "path.png", "path")
    patches = drawn[0].axes[0].patches
    obstacles = [p for p in patches if p.get_label() == "obstacle" or p.get_facecolor()[:3] == (0.45,) * 3]
    assert any(isinstance(p, Circle) and p.center == (3.0, -2.0) and p.radius == 0.2 for p in obstacles)
    boxes = [p for p in obstacles if isinstance(p, Polygon)]
    assert len(boxes) == 1 and np.allclose(boxes[0].get_xy()[:4], wall.corners())


def _gap_run(final: tuple[float, float, float], speed: float = 0.0, touch: bool = False):
    """through_gap's metrics for a run whose object ends at ``final``, the coordinator having planned once at
    0 s and again at 12 s, the second plan ending at the goal."""
    scenario = load_scenario(builtin_path("through_gap"))
    plan, state = EXAMPLES["path_plan"], EXAMPLES["object_state"]
    first = replace(plan, times_s=(1.0, 27.0), points=(0.0, 0.0, 0.0, 2.6, 0.0, 0.0), length_m=2.6)
    again = replace(plan, sim_time_s=12.0, index=1, reason="strayed", times_s=(12.0, 30.0),
                    points=(1.0, 0.4, 0.0, 2.6, 0.0, 0.0), length_m=1.65)  # fmt: skip
    poses = [(t, (min(2.6, 0.1 * t), 0.0, 0.0)) for t in range(0, 26)] + [(t, final) for t in range(26, 40)]
    states = [replace(state, step=500 * t, sim_time_s=float(t), pose=q, velocity=(0.0, 0.0, 0.0))
              for t, q in poses]  # fmt: skip
    states[-1] = replace(states[-1], velocity=(speed, 0.0, 0.0))
    bump = WorldEvent(step=5000, sim_time_s=10.0, kind=EventKind.OBSTACLE_TOUCHED, subject=OBJECT_SUBJECT,
                      detail=obstacle_detail(1, scenario.obstacles[1]))  # fmt: skip
    bumps = [bump] if touch else []
    return compute_metrics(scenario, _records(first, *states[:12], again, *states[12:], *bumps))


def test_a_goal_run_is_measured_against_the_goal_and_the_plans_it_followed() -> None:
    metrics = _gap_run((2.58, 0.01, 0.02))
    goal = metrics.goal
    assert goal is not None and goal.reached and goal.reached_at_s == 26.0
    assert goal.completion_s == 25.0  # from the first plan's first motion, at 1 s
    assert (goal.planned_s, goal.path_length_m, goal.straight_m, goal.replans) == (26.0, 2.6, 2.6, 1)
    assert goal.final_position_error_m == pytest.approx(0.0224, abs=1e-4)
    # tracking follows each plan from when it was made: the second starts off the first, at (1.0, 0.4)
    scenario = load_scenario(builtin_path("through_gap"))
    plans = [replace(EXAMPLES["path_plan"], times_s=(1.0, 27.0), points=(0.0, 0.0, 0.0, 2.6, 0.0, 0.0)),
             replace(EXAMPLES["path_plan"], sim_time_s=12.0, times_s=(12.0, 30.0),
                     points=(1.0, 0.4, 0.0, 2.6, 0.0, 0.0))]  # fmt: skip
    path = desired_path(scenario, plans)
    assert path.sample(11.99).q[1] == 0.0 and path.sample(12.0).q.tolist() == [1.0, 0.4, 0.0]
    assert path.sample(40.0).q.tolist() == [2.6, 0.0, 0.0]
    rows = dict(metrics_rows(metrics))
    assert rows["goal reached (within 0.05 m, 0.05 rad, by 38 s)"] == "yes, at 26.0 s"
    assert rows["replans"] == "1"


@pytest.mark.parametrize(
    ("final", "speed", "touch"),
    [((2.5, 0.0, 0.0), 0.0, False), ((2.6, 0.0, 0.08), 0.0, False), ((2.6, 0.0, 0.0), 0.05, False),
     ((2.6, 0.0, 0.0), 0.0, True)],
    ids=["short", "turned", "still moving", "touched a wall"],
)  # fmt: skip
def test_a_goal_is_not_reached_short_turned_moving_or_after_touching_an_obstacle(final, speed, touch) -> None:
    goal = _gap_run(final, speed, touch).goal
    assert goal is not None and not goal.reached


def test_the_laws_last_estimates_are_judged_against_the_mass_and_sliding_force_with_loads_dropped() -> None:
    # adaptive_drop: 5 kg on mu 0.3, three 2 kg loads at 6, 10 and 14 s; at 12 s two have been dropped
    scenario = load_scenario(builtin_path("adaptive_drop"))
    final = replace(EXAMPLES["object_state"], sim_time_s=12.0, pose=(1.2, 0.0, 0.15))
    log = replace(EXAMPLES["coordinator_log"], theta_hat=(6.3, 0.0, 0.0, 1.0),
                  psi_hat=(27.0, 0.0, 0.0, 0.0, 0.0, 0.0))  # fmt: skip
    mass_error, friction_error = estimate_errors(scenario, final, log)
    assert mass_error == pytest.approx((6.3 - 9.0) / 9.0)
    assert friction_error == pytest.approx((27.0 - 0.3 * 9.0 * 9.81) / (0.3 * 9.0 * 9.81))
    # the PD baseline has no estimates, and a run's metrics carry the last ones
    assert estimate_errors(scenario, final, replace(log, controller="pd")) == (None, None)
    metrics = compute_metrics(scenario, _records(final, log))
    assert (metrics.mass_estimate_error, metrics.friction_estimate_error) == (mass_error, friction_error)
