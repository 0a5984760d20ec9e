"""A scenario's trajectory planned through its obstacles to a goal pose (``quadteam scenarios plan``).

The object's way is planned from its initial pose (``coordinator.object_path``: OMPL, the footprint kept
``room_m`` from every obstacle, by default the robot kind's length, the depth of a robot pushing at a face),
timed at a speed the team can follow, held at the goal for ``hold_s``, and checked as the trajectory it
becomes (``protocol.course.check_path_clear``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from coordinator.object_path import PathRequest, path_length_m, plan_path, seed_planning, timed_trajectory
from protocol.course import check_path_clear
from protocol.errors import FieldError
from protocol.scenario import Scenario

PATH_START_S = 1.0
"""when the planned trajectory starts moving, s: the robots' first second at their faces"""


@dataclass(frozen=True, slots=True)
class PlannedCourse:
    """A scenario whose trajectory was planned, and what the plan measured."""

    scenario: Scenario
    length_m: float
    """of the path of p"""
    path_s: float
    """how long the trajectory moves"""


def plan_course(
    scenario: Scenario,
    goal: tuple[float, float, float],
    room_m: float,
    speed_mps: float = 0.1,
    yaw_rate_rps: float = 0.1,
    hold_s: float = 8.0,
) -> PlannedCourse:
    """``scenario`` with its trajectory replaced by a planned way from the object's initial pose to ``goal``
    (x, y, yaw of p), and its duration by the way's end plus ``hold_s``. Raises FieldError (the planner's
    ``NoPath`` among them) naming what stands in the way."""
    if not (math.isfinite(hold_s) and hold_s >= 0):
        raise FieldError("hold", f"must be a finite number >= 0, got {hold_s}")
    seed_planning(scenario.seed)
    request = PathRequest(scenario.object.initial_pose, goal, scenario.object.outline_about_p(),
                          scenario.obstacles, room_m)  # fmt: skip
    waypoints = plan_path(request)
    spec = timed_trajectory(waypoints, PATH_START_S, speed_mps, yaw_rate_rps)
    planned = replace(scenario, trajectory=spec, duration_s=spec.times_s[-1] + hold_s)
    check_path_clear(planned)
    return PlannedCourse(planned, path_length_m(waypoints), spec.times_s[-1] - spec.times_s[0])
