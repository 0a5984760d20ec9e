"""Variants of a scenario: the same task with what the team does not know drawn again (``reproduce --seeds``).

A finding measured on one hand-made scenario may hold only because of where its numbers fell. Variant k of a
scenario keeps its task (the path, the robots' faces and offsets, which events happen) and draws again, from
``numpy.random.default_rng(k)``, uniformly, what the team never reads:

- the object's mass times [0.9, 1.2] (its inertia stays a solid box's, or is scaled with the mass);
- its centre of mass moved by up to 10 % of the half-size along each axis (kept within 35 % of it);
- every terrain patch's friction times [0.9, 1.15] (so a slippery patch stays the slippery one);
- each load's mass times [0.9, 1.2], its drop time by up to 0.5 s, its position by up to 0.05 m;
- each robot's start by up to 0.05 m along each axis and 0.05 rad of yaw.

The ranges are small on purpose: they change the numbers a controller meets, not the experiment (a much
lighter ``heavy_join`` object would not need the robot that joins). Variant 0 is the scenario itself; variant
k's ``seed`` field is k, so its reports say which variant they are. The same scenario and k give the same
variant.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from protocol.errors import FieldError
from protocol.scenario import LoadDrop, ObjectSpec, RobotSpec, Scenario, solid_box_inertia

MASS_SCALE = (0.9, 1.2)
FRICTION_SCALE = (0.9, 1.15)
COM_SHIFT = 0.10
"""of the half-size, along each axis"""
COM_LIMIT = 0.35
"""of the half-size: the moved COM stays within it (or where it was, if the scenario put it farther out)"""
DROP_TIME_S = 0.5
DROP_POSITION_M = 0.05
START_M, START_RAD = 0.05, 0.05


def _object(obj: ObjectSpec, rng: np.random.Generator) -> ObjectSpec:
    mass = obj.mass_kg * float(rng.uniform(*MASS_SCALE))
    if obj.inertia == solid_box_inertia(obj.size, obj.mass_kg):
        inertia = solid_box_inertia(obj.size, mass)
    else:
        inertia = tuple(i * mass / obj.mass_kg for i in obj.inertia)
    com = []
    for axis in range(2):
        half = obj.size[axis] / 2
        limit = max(COM_LIMIT * half, abs(obj.com_offset[axis]))
        moved = obj.com_offset[axis] + float(rng.uniform(-COM_SHIFT, COM_SHIFT)) * half
        com.append(float(np.clip(moved, -limit, limit)))
    return replace(obj, mass_kg=mass, inertia=inertia, com_offset=(com[0], com[1]))


def _load(load: LoadDrop, size: tuple[float, ...], duration_s: float, rng: np.random.Generator) -> LoadDrop:
    mass = load.mass_kg * float(rng.uniform(*MASS_SCALE))
    at_s = float(np.clip(load.at_s + rng.uniform(-DROP_TIME_S, DROP_TIME_S), 0.0, duration_s))
    # on the object: its centre no farther out than half the load inside the edge (or where it was)
    limit = np.maximum(np.asarray(size[:2]) / 2 - np.asarray(load.size[:2]) / 2, np.abs(load.position))
    position = np.clip(
        np.asarray(load.position) + rng.uniform(-DROP_POSITION_M, DROP_POSITION_M, 2), -limit, limit
    )
    return replace(load, at_s=at_s, mass_kg=mass, position=(float(position[0]), float(position[1])))


def _robot(robot: RobotSpec, rng: np.random.Generator) -> RobotSpec:
    dx, dy = rng.uniform(-START_M, START_M, 2)
    dyaw = rng.uniform(-START_RAD, START_RAD)
    x, y, yaw = robot.start
    return replace(robot, start=(float(x + dx), float(y + dy), float(yaw + dyaw)))


def variant(scenario: Scenario, k: int) -> Scenario:
    """Variant ``k`` (int >= 0) of ``scenario``: itself for 0, else its unknowns drawn again (module doc)."""
    if not isinstance(k, int) or isinstance(k, bool) or k < 0:
        raise FieldError("variant", f"k must be an integer >= 0, got {k!r}")
    if k == 0:
        return scenario
    rng = np.random.default_rng(k)
    obj = _object(scenario.object, rng)
    terrain = tuple(
        replace(patch, friction=patch.friction * float(rng.uniform(*FRICTION_SCALE)))
        for patch in scenario.terrain
    )
    events = tuple(_load(e, obj.size, scenario.duration_s, rng) for e in scenario.events)
    robots = tuple(_robot(r, rng) for r in scenario.robots)
    return replace(scenario, seed=k, object=obj, terrain=terrain, events=events, robots=robots)
