"""``metrics.json``'s values and what a run tells its user about them."""

from __future__ import annotations

from dataclasses import replace

from quadteam.report.metrics import RunMetrics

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
