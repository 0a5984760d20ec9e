"""The one builder of the small box-pushing worlds that tests, benchmarks and the soak run.

A box on ground of one friction, to be pushed along +x on a straight line, with the robots given. Built as a
``Scenario`` (validated like any scenario file) and written as TOML with ``protocol.scenario.scenario_toml``
for the processes that read a file.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from protocol.scenario import (
    ObjectSpec,
    RobotSpec,
    Scenario,
    TerrainPatch,
    TrajectorySpec,
    scenario_toml,
    solid_box_inertia,
)

GROUND_M = (-20.0, 20.0, -20.0, 20.0)
"""the ground's extent (x_min, x_max, y_min, y_max), m: far beyond any of these runs"""


def box_world(
    name: str,
    duration_s: float,
    robots: Sequence[RobotSpec],
    *,
    path_x_m: float,
    path_times_s: tuple[float, float] | None = None,
    mass_kg: float = 4.0,
    size_m: tuple[float, float, float] = (0.8, 0.6, 0.4),
    friction: float = 0.3,
    ground_m: tuple[float, float, float, float] = GROUND_M,
) -> Scenario:
    """A solid box of ``size_m`` and ``mass_kg`` at the origin, its desired path a line from there to
    (``path_x_m``, 0) over ``path_times_s`` (default: the whole run), on ground of ``friction``."""
    times = path_times_s if path_times_s is not None else (0.0, duration_s)
    obj = ObjectSpec(
        shape="box",
        size=size_m,
        mass_kg=mass_kg,
        com_offset=(0.0, 0.0),
        inertia=solid_box_inertia(size_m, mass_kg),
        reference_point=(0.0, 0.0),
        initial_pose=(0.0, 0.0, 0.0),
    )
    path = TrajectorySpec(kind="line", times_s=times, points=((0.0, 0.0, 0.0), (path_x_m, 0.0, 0.0)))
    return Scenario(
        name=name,
        duration_s=duration_s,
        seed=0,
        object=obj,
        terrain=(TerrainPatch(friction=friction, region=ground_m),),
        trajectory=path,
        robots=tuple(robots),
    )


def write_world(scenario: Scenario, path: Path) -> Path:
    """Write ``scenario`` (from ``box_world``) as a scenario file at ``path``; returns ``path``."""
    path.write_text(scenario_toml(scenario))
    return path
