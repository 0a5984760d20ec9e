"""What a path asks of the team's pushes, from what the outline says: the nominal sliding demand.

The object's mass and friction are unknown, but the way its footprint rubs on the ground is not: sliding
with body twist (v, omega), each patch k of the footprint at r_k (about p) moves at v_k = v + omega z x r_k,
and Coulomb friction resists it along -v_k / |v_k| in proportion to the weight it carries, w_k. Per unit of
mu m g the pushes must give

    f = sum_k w_k v_k / |v_k|,    M = sum_k w_k r_k x (v_k / |v_k|)        (F_x, F_y, M; object frame about p)

which sets the directions a path needs, and how they change along it, whatever the object weighs. With no
measurement yet the pressure is taken uniform (the centre of mass under the footprint's centroid, the
adaptive law's prior); :mod:`quadteam.team.feasibility` uses the same sum with a scenario's true centre of
mass. Inertia is left out: at the paths' accelerations it is a few percent of the sliding force.
"""

from __future__ import annotations

import math

import numpy as np

from protocol.geometry import rotation
from protocol.trajectory import Trajectory

GRID = (9, 7)
"""footprint points along x and y: enough that the moment of a turn is within a few percent"""
SAMPLES = 11
"""instants of the rest of the path at which its demand is taken"""
REST_SPEED_MPS = 1e-4
"""a footprint point slower than this does not slide"""


def grid(footprint_about_p: tuple[float, ...], nx: int = GRID[0], ny: int = GRID[1]) -> np.ndarray:
    """Cell centres of an ``nx`` x ``ny`` grid over the footprint (x_min, x_max, y_min, y_max), object frame
    about p, m. (nx ny, 2)"""
    x0, x1, y0, y1 = footprint_about_p
    gx = x0 + (np.arange(nx) + 0.5) / nx * (x1 - x0)
    gy = y0 + (np.arange(ny) + 0.5) / ny * (y1 - y0)
    x, y = (a.ravel() for a in np.meshgrid(gx, gy))
    return np.stack([x, y], axis=1)


def sliding_wrench(
    points: np.ndarray, weights: np.ndarray, qd_body: np.ndarray, scale: float = 1.0
) -> np.ndarray:
    """(F_x, F_y, M): ``scale`` (mu m g, N) times the module's sum, for footprint ``points`` (k, 2) carrying
    ``weights`` (k,, summing to 1) of the weight, the object moving at ``qd_body`` (3,: m/s, m/s, rad/s,
    object frame at p). Zero at rest. (3,)"""
    velocity = qd_body[:2] + qd_body[2] * np.stack([-points[:, 1], points[:, 0]], axis=1)  # (k, 2)
    speed = np.linalg.norm(velocity, axis=1)  # (k,)
    moving = speed > REST_SPEED_MPS
    push = np.zeros_like(velocity)  # (k, 2): what each point's friction asks of the pushes
    push[moving] = (scale * weights[moving] / speed[moving])[:, None] * velocity[moving]
    force = push.sum(axis=0)
    moment = float(np.sum(points[:, 0] * push[:, 1] - points[:, 1] * push[:, 0]))
    return np.array([force[0], force[1], moment])


def half_diagonal_m(footprint_about_p: tuple[float, ...]) -> float:
    """Half the footprint's diagonal, m: the lever that makes a moment weigh like a force (M / h)."""
    x0, x1, y0, y1 = footprint_about_p
    return 0.5 * math.hypot(x1 - x0, y1 - y0)


def path_demand(
    footprint_about_p: tuple[float, ...], trajectory: Trajectory, from_s: float, samples: int = SAMPLES
) -> np.ndarray:
    """The nominal demand (uniform pressure) at ``samples`` instants of the path from ``from_s`` to its end,
    each in the object's desired frame then, the moment divided by :func:`half_diagonal_m`; the instants at
    which the path holds still are left out (nothing is asked there). (k, 3), k <= samples; (0, 3) once the
    path has ended or where it never moves."""
    start = max(from_s, trajectory.start_s)
    if start >= trajectory.end_s:
        return np.zeros((0, 3))
    points = grid(footprint_about_p)
    weights = np.full(len(points), 1.0 / len(points))
    lever = half_diagonal_m(footprint_about_p)
    rows = []
    for t in np.linspace(start, trajectory.end_s, samples):
        desired = trajectory.sample(float(t))
        qd_body = np.array([*(rotation(float(desired.q[2])).T @ desired.qd[:2]), desired.qd[2]])
        wrench = sliding_wrench(points, weights, qd_body)
        if float(np.linalg.norm(wrench)) > 1e-6:
            rows.append([wrench[0], wrench[1], wrench[2] / lever])
    return np.array(rows).reshape(-1, 3)
