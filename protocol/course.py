"""Whether a scenario's trajectory keeps the object clear of its obstacles: checked when a run is started.

Not part of constructing a :class:`protocol.scenario.Scenario` (which checks that the object and the robots
start clear), since sampling the path needs :mod:`protocol.trajectory`, which reads the scenario's
trajectory spec. ``quadteam run``, ``quadteam compare`` and the simulator check it before anything starts.
"""

from __future__ import annotations

import math

import numpy as np

from protocol.errors import ScenarioError
from protocol.obstacles import SAMPLE_STEP_M, first_hit, reach_m
from protocol.scenario import Scenario
from protocol.trajectory import Trajectory

_PROBE_S = 0.05
"""the path is first sampled this often to find how fast its outline moves, s"""


def check_path_clear(scenario: Scenario) -> None:
    """Raise ScenarioError naming ``obstacle[i]`` if the trajectory takes the object's footprint (its parts
    included) into an obstacle, and when. The path is sampled so that no point of the footprint moves more
    than ``SAMPLE_STEP_M`` between two samples."""
    if not scenario.obstacles or scenario.trajectory is None:
        return  # a goal's way is planned clear by the coordinator
    outline = scenario.object.outline_about_p()
    path = Trajectory.from_spec(scenario.trajectory)
    reach = reach_m(outline)
    probe = np.linspace(path.start_s, path.end_s, max(2, math.ceil(path.duration_s / _PROBE_S) + 1))
    poses = np.array([path.sample(float(t)).q for t in probe])
    # how far a point of the outline moves between two probes at most: p's step plus the yaw's at the reach
    step = np.hypot(*np.diff(poses[:, :2], axis=0).T) + reach * np.abs(np.diff(poses[:, 2]))
    per_probe = max(1, math.ceil(2.0 * float(step.max(initial=0.0)) / SAMPLE_STEP_M))
    times = np.linspace(path.start_s, path.end_s, (len(probe) - 1) * per_probe + 1)
    hit = first_hit(times, np.array([path.sample(float(t)).q for t in times]), outline, scenario.obstacles)
    if hit is not None:
        i, at_s = hit
        raise ScenarioError(
            f"obstacle[{i}]",
            f"the trajectory takes the object into it at {at_s:.2f} s ({scenario.obstacles[i].describe()})",
        )
