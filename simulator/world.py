"""Building the MuJoCo world of a scenario with MjSpec: terrain patches, obstacles, the object, the loads.

Contact conventions (what makes the scenario's frictions the ones that act):
- terrain cells have geom priority 2, so a cell's friction governs every contact on it (MuJoCo would otherwise
  take the larger of the two frictions);
- the object and loads have priority 0; a robot's push plate has priority 2 and friction 0 (the paper
  assumes a frictionless robot-object contact);
- collision bits: terrain 1, object and loads 1|2, robots' bodies 2 and feet 1|2, so a pusher floating on its
  planar joints never touches the ground while legged robots' feet do; obstacles 1|2, so everything that
  moves bumps them (they and the terrain are both fixed to the world, and MuJoCo never collides geoms of one
  body).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import pairwise

import mujoco
import numpy as np

from protocol.obstacles import OBSTACLE_HEIGHT_M, Obstacle, ObstacleShape
from protocol.scenario import LoadDrop, ObjectSpec, Scenario, TerrainPatch

TERRAIN_PRIORITY = 2
TERRAIN_BITS = 1
OBJECT_BITS = 3
TERRAIN_THICKNESS_M = 0.1
CATCH_FLOOR_Z_M = -1.0
OBJECT_BODY = "object"
REFERENCE_SITE = "object_p"


@dataclass(frozen=True, slots=True)
class TerrainCell:
    """A rectangle of ground with one friction: the patches, flattened so no two cells overlap."""

    region: tuple[float, float, float, float]
    friction: float


def terrain_cells(patches: tuple[TerrainPatch, ...]) -> list[TerrainCell]:
    """Flatten overlapping patches (later wins) into disjoint cells, merging runs along x of equal friction.

    The grid of all patch edges splits the plane into rectangles; each takes the friction of the last patch
    covering it, and cells outside every patch have no ground.
    """
    xs = sorted({v for p in patches for v in p.region[:2]})
    ys = sorted({v for p in patches for v in p.region[2:]})
    cells: list[TerrainCell] = []
    for y0, y1 in pairwise(ys):
        run: tuple[float, float, float] | None = None  # x0, x1, friction of the current run
        for x0, x1 in pairwise(xs):
            cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
            friction = next((p.friction for p in reversed(patches) if p.contains(cx, cy)), None)
            if run is not None and friction == run[2] and math.isclose(run[1], x0):
                run = (run[0], x1, run[2])
                continue
            if run is not None:
                cells.append(TerrainCell((run[0], run[1], y0, y1), run[2]))
            run = None if friction is None else (x0, x1, friction)
        if run is not None:
            cells.append(TerrainCell((run[0], run[1], y0, y1), run[2]))
    return cells


def yaw_quat(yaw: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation by ``yaw`` about z."""
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def _add_terrain(spec: mujoco.MjSpec, scenario: Scenario) -> None:
    for i, cell in enumerate(terrain_cells(scenario.terrain)):
        x0, x1, y0, y1 = cell.region
        shade = 0.35 + 0.4 * min(cell.friction, 1.0)
        spec.worldbody.add_geom(
            name=f"terrain_{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[(x1 - x0) / 2, (y1 - y0) / 2, TERRAIN_THICKNESS_M / 2],
            pos=[(x0 + x1) / 2, (y0 + y1) / 2, -TERRAIN_THICKNESS_M / 2],
            friction=[cell.friction, 0.005, 0.0001],
            priority=TERRAIN_PRIORITY,
            contype=TERRAIN_BITS,
            conaffinity=TERRAIN_BITS,
            rgba=[0.3, shade, 0.3, 1.0],
        )
    # catches anything pushed off the terrain so nothing falls for ever
    spec.worldbody.add_geom(
        name="catch_floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 1],
        pos=[0, 0, CATCH_FLOOR_Z_M],
        contype=TERRAIN_BITS,
        conaffinity=TERRAIN_BITS,
        rgba=[0.1, 0.1, 0.1, 1],
    )


def obstacle_name(index: int) -> str:
    """The geom name of the scenario's ``index``-th obstacle (0 first)."""
    return f"obstacle_{index}"


def _add_obstacle(spec: mujoco.MjSpec, index: int, obstacle: Obstacle) -> None:
    half_x, half_y = obstacle.half_extents()
    if obstacle.shape == ObstacleShape.CYLINDER:
        kind, size = mujoco.mjtGeom.mjGEOM_CYLINDER, [half_x, OBSTACLE_HEIGHT_M / 2, 0.0]
    else:
        kind, size = mujoco.mjtGeom.mjGEOM_BOX, [half_x, half_y, OBSTACLE_HEIGHT_M / 2]
    spec.worldbody.add_geom(
        name=obstacle_name(index),
        type=kind,
        size=size,
        pos=[obstacle.center[0], obstacle.center[1], OBSTACLE_HEIGHT_M / 2],
        quat=yaw_quat(obstacle.yaw_rad),
        contype=OBJECT_BITS,
        conaffinity=OBJECT_BITS,
        friction=[0.5, 0.005, 0.0001],
        rgba=[0.55, 0.55, 0.6, 1.0],
    )


def object_centre_pose(obj: ObjectSpec) -> tuple[np.ndarray, float]:
    """World position of the object's geometric centre and its yaw, from the initial pose of p."""
    x_p, y_p, yaw = obj.initial_pose
    c, s = math.cos(yaw), math.sin(yaw)
    rx, ry = obj.reference_point
    centre = np.array([x_p - (c * rx - s * ry), y_p - (s * rx + c * ry), obj.size[2] / 2])
    return centre, yaw


def _add_object(spec: mujoco.MjSpec, obj: ObjectSpec) -> None:
    centre, yaw = object_centre_pose(obj)
    body = spec.worldbody.add_body(name=OBJECT_BODY, pos=centre, quat=yaw_quat(yaw))
    body.add_freejoint(name="object_free")
    # the truth of the object: mass, COM and inertia set explicitly, geoms carry no mass
    body.explicitinertial = True
    body.mass = obj.mass_kg
    body.ipos = [obj.com_offset[0], obj.com_offset[1], 0.0]
    body.inertia = list(obj.inertia)
    geom_kw = {
        "type": mujoco.mjtGeom.mjGEOM_BOX,
        "contype": OBJECT_BITS,
        "conaffinity": OBJECT_BITS,
        "mass": 0.0,
        "friction": [0.5, 0.005, 0.0001],
        "rgba": [0.75, 0.55, 0.3, 1.0],
    }
    body.add_geom(name="object_box", size=[s / 2 for s in obj.size], **geom_kw)
    for i, part in enumerate(obj.parts):
        body.add_geom(
            name=f"object_part_{i}", size=[s / 2 for s in part.size], pos=list(part.position), **geom_kw
        )
    body.add_site(
        name=REFERENCE_SITE, pos=[obj.reference_point[0], obj.reference_point[1], 0.0], size=[0.02, 0, 0]
    )


def build_world_spec(scenario: Scenario, physics_dt_s: float) -> mujoco.MjSpec:
    """The world of ``scenario`` without robots: they are attached when their agents ask to be spawned."""
    spec = mujoco.MjSpec()
    spec.modelname = f"quadteam_{scenario.name}"
    spec.option.timestep = physics_dt_s
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720
    spec.worldbody.add_light(name="sun", pos=[0, 0, 6], dir=[0, 0, -1])
    _add_terrain(spec, scenario)
    for index, obstacle in enumerate(scenario.obstacles):
        _add_obstacle(spec, index, obstacle)
    _add_object(spec, scenario.object)
    return spec


def load_name(index: int) -> str:
    """The body name of the ``index``-th load dropped (0 first)."""
    return f"load_{index}"


def add_load(
    spec: mujoco.MjSpec,
    index: int,
    drop: LoadDrop,
    object_xpos: np.ndarray,
    object_xmat: np.ndarray,
    object_height_m: float,
) -> str:
    """Attach load ``index`` 5 cm above the object's top at ``drop.position`` (object frame); its name."""
    local = np.array([drop.position[0], drop.position[1], object_height_m / 2 + drop.size[2] / 2 + 0.05])
    pos = object_xpos + object_xmat.reshape(3, 3) @ local
    name = load_name(index)
    body = spec.worldbody.add_body(name=name, pos=pos)
    body.add_freejoint(name=f"{name}_free")
    sx, sy, sz = drop.size
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[sx / 2, sy / 2, sz / 2],
        mass=drop.mass_kg,
        contype=OBJECT_BITS,
        conaffinity=OBJECT_BITS,
        rgba=[0.4, 0.4, 0.8, 1.0],
    )
    return name
