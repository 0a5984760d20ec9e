"""The report's figures, drawn headless with matplotlib's Agg backend and saved as PNG.

Each function draws one figure from a run's log (or several runs' logs, for a comparison) and writes it to the
path it is given. Times are s of simulated time; lengths m; angles rad; forces N.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: before pyplot is imported

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Circle, Polygon, Rectangle

from coordinator.object_model import N_PSI, N_THETA
from protocol.messages import EventKind
from protocol.obstacles import ObstacleShape
from protocol.scenario import Scenario
from protocol.schema import FACES
from quadteam.recording.runlog import RunLog
from quadteam.report.metrics import TrackingSeries
from quadteam.report.phases import Phase
from quadteam.team.feasibility import GRAVITY_MPS2, loaded_mass_kg

DPI = 110
EVENT_STYLES = {
    EventKind.LOAD_DROPPED: ("tab:red", "-", "load dropped"),
    EventKind.ROBOT_JOINED: ("tab:green", "--", "robot joins"),
    EventKind.ROBOT_LEFT: ("tab:purple", "--", "robot leaves"),
    EventKind.ROBOT_DROPPED: ("tab:purple", ":", "robot dropped"),
    "terrain": ("tab:brown", "-.", "terrain change"),
}
THETA_LABELS = ("m (kg)", "m r_x (kg m)", "m r_y (kg m)", "I_p (kg m²)")
ERROR_LABELS = ("position error |p - p_d| (m)", "yaw error (rad)")
PSI_LABELS = ("μ m g (N)", "viscous force (N s/m)", "Coulomb torque (N m)", "viscous torque (N m s)",
              "μ g m r_x (N m)", "μ g m r_y (N m)")  # fmt: skip


@dataclass(frozen=True, slots=True)
class Marker:
    """A vertical line on a time axis: an event of the run at ``t_s``."""

    t_s: float
    kind: str
    label: str


def event_markers(run: RunLog, phases: Sequence[Phase]) -> list[Marker]:
    """Load drops, robots joining after the start or leaving, and terrain changes (phase boundaries)."""
    t0 = run.states[0].sim_time_s if run.states else 0.0
    markers = []
    for e in run.events:
        if e.kind == EventKind.ROBOT_JOINED and e.sim_time_s <= t0:
            continue
        if e.kind in EVENT_STYLES:
            markers.append(Marker(e.sim_time_s, e.kind, f"{e.subject}" if e.subject else e.kind))
    terrain = [p for p in phases if p.kind == "terrain"]
    markers += [Marker(p.start_s, "terrain", p.name) for p in terrain[1:]]
    return sorted(markers, key=lambda m: m.t_s)


def _draw_markers(ax: Axes, markers: Sequence[Marker], legend: bool) -> None:
    shown: set[str] = set()
    for m in markers:
        color, style, label = EVENT_STYLES[m.kind]
        ax.axvline(m.t_s, color=color, linestyle=style, linewidth=1.0, alpha=0.8,
                   label=label if legend and m.kind not in shown else None)  # fmt: skip
        shown.add(m.kind)


def _outline(scenario: Scenario, pose: np.ndarray) -> np.ndarray:
    """The object's footprint corners (4, 2) in the world, for the pose of p."""
    x0, x1, y0, y1 = scenario.object.footprint_about_p()
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return corners @ np.array([[c, s], [-s, c]]) + pose[:2]


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _finish_stacked(
    fig: plt.Figure,
    top: Axes,
    bottom: Axes,
    markers: Sequence[Marker],
    ylabels: tuple[str, str],
    title: str,
    path: Path,
) -> Path:
    """Two time axes, one above the other: the run's events on both, labels, grid; saved."""
    _draw_markers(top, markers, legend=True)
    _draw_markers(bottom, markers, legend=False)
    top.set_ylabel(ylabels[0])
    bottom.set_ylabel(ylabels[1])
    bottom.set_xlabel("simulated time (s)")
    top.set_title(title)
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    return _save(fig, path)


def _top_view_size(series: TrackingSeries) -> tuple[float, float]:
    """A figure size (in) whose shape follows the motion's extent plus the 1 m margin, so little is blank."""
    xy = np.vstack([series.q[:, :2], series.q_d[:, :2]]) if len(series.t) else np.zeros((1, 2))
    dx, dy = np.ptp(xy, axis=0) + 2.0
    return 9.0, float(np.clip(9.0 * dy / dx + 1.0, 3.5, 8.0))


def plot_path(scenario: Scenario, run: RunLog, series: TrackingSeries, path: Path, title: str) -> Path:
    """Top view: desired and measured path of p, the object's outline now and then, contacts, terrain."""
    fig, ax = plt.subplots(figsize=_top_view_size(series))
    if len(scenario.terrain) > 1:
        frictions = sorted({p.friction for p in scenario.terrain})
        cmap = plt.get_cmap("YlGn")
        for patch in scenario.terrain:
            x0, x1, y0, y1 = patch.region
            shade = cmap(0.15 + 0.5 * frictions.index(patch.friction) / max(1, len(frictions) - 1))
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color=shade, alpha=0.5, zorder=0,
                                   label=f"ground μ = {patch.friction:g}"))  # fmt: skip
    for k, obstacle in enumerate(scenario.obstacles):
        style = {"color": "0.45", "zorder": 1, "label": "obstacle" if k == 0 else None}
        if obstacle.shape == ObstacleShape.CYLINDER:
            ax.add_patch(Circle(obstacle.center, obstacle.half_extents()[0], **style))
        else:
            ax.add_patch(Polygon(obstacle.corners(), closed=True, **style))
    ax.plot(series.q_d[:, 0], series.q_d[:, 1], "k--", linewidth=1.5, label="desired path of p")
    ax.plot(series.q[:, 0], series.q[:, 1], color="tab:blue", linewidth=2.0, label="measured path of p")
    n = len(series.t)
    for k, i in enumerate(np.linspace(0, n - 1, 6).astype(int) if n else []):
        ax.add_patch(Polygon(_outline(scenario, series.q_d[i]), closed=True, fill=False, edgecolor="0.4",
                             linestyle=":", label="desired outline" if k == 0 else None))  # fmt: skip
        ax.add_patch(Polygon(_outline(scenario, series.q[i]), closed=True, fill=False, edgecolor="tab:blue",
                             alpha=0.6, label="object outline" if k == 0 else None))  # fmt: skip
    colors = plt.get_cmap("tab10")
    for j, rid in enumerate(run.robot_ids()):
        robot = run.robot_series(rid)
        if len(robot.contact_t):
            pts = robot.contact_points[:: max(1, len(robot.contact_points) // 300)]
            ax.scatter(pts[:, 0], pts[:, 1], s=6, color=colors(j + 1), label=f"{rid} contact points")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.set_aspect("equal")
    # the terrain patches can be far larger than the motion: frame the motion
    xy = np.vstack([series.q[:, :2], series.q_d[:, :2]]) if n else np.zeros((1, 2))
    lo, hi = xy.min(axis=0) - 1.0, xy.max(axis=0) + 1.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def plot_errors(series: TrackingSeries, markers: Sequence[Marker], path: Path, title: str) -> Path:
    """Position error and yaw error of p over time, with the run's events as vertical lines."""
    fig, (ax_p, ax_y) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    ax_p.plot(series.t, series.position_error, color="tab:blue", label="position error")
    ax_y.plot(series.t, series.yaw_error, color="tab:orange", label="yaw error")
    ax_y.axhline(0.0, color="0.5", linewidth=0.8)
    return _finish_stacked(fig, ax_p, ax_y, markers, ERROR_LABELS, title, path)


def plot_allocation(run: RunLog, markers: Sequence[Marker], path: Path, title: str) -> Path:
    """Each robot's allocated push force and contact offset d_i over time (from the coordinator's log)."""
    fig, (ax_f, ax_d) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    colors = plt.get_cmap("tab10")
    for j, rid in enumerate(run.robot_ids()):
        robot = run.robot_series(rid)
        ax_f.plot(robot.alloc_t, robot.force_n, color=colors(j + 1), label=rid)
        offset = np.where(robot.in_contact, robot.offset_m, np.nan)  # no offset is applied without contact
        ax_d.plot(robot.alloc_t, offset, color=colors(j + 1), label=f"{rid} (in contact)")
    labels = ("allocated force F_i (N)", "contact offset d_i (m)")
    return _finish_stacked(fig, ax_f, ax_d, markers, labels, title, path)


def plot_faces(run: RunLog, markers: Sequence[Marker], path: Path, title: str) -> Path:
    """The face each robot is assigned over time (from the coordinator's log), bold while it pushes: where
    the coordinator sent robots to another face, and how long each took to push there."""
    fig, ax = plt.subplots(figsize=(9, 3.5))
    colors = plt.get_cmap("tab10")
    rows = {name: k for k, name in enumerate(FACES)}
    ids = run.robot_ids()
    for j, rid in enumerate(ids):
        seen = [(log.sim_time_s, rows[log.faces[i]], log.in_contact[i] > 0.5)
                for log in run.coordinator for i, r in enumerate(log.robots) if r == rid]  # fmt: skip
        if not seen:
            continue
        t, row, pushing = (np.array(v, dtype=float) for v in zip(*seen, strict=True))
        level = row + 0.25 * (j - (len(ids) - 1) / 2) / max(1, len(ids))  # robots on one face side by side
        ax.step(t, level, where="post", color=colors(j + 1), linewidth=1.0, alpha=0.5)
        ax.plot(t, np.where(pushing > 0.5, level, np.nan), color=colors(j + 1), linewidth=3.0, label=rid)
    ax.set_yticks(range(len(FACES)), [f"face {name}" for name in FACES])
    ax.set_ylim(-0.5, len(FACES) - 0.5)
    _draw_markers(ax, markers, legend=True)
    ax.set_xlabel("simulated time (s)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    return _save(fig, path)


def true_mass(scenario: Scenario, t: np.ndarray) -> np.ndarray:
    """The object's mass plus the loads dropped on it by each time ``t`` (n,), kg. (n,)"""
    return np.array([loaded_mass_kg(scenario, float(ti)) for ti in t])


def plot_estimates(
    scenario: Scenario, run: RunLog, markers: Sequence[Marker], path: Path, title: str
) -> Path:
    """The adaptive law's estimates Theta_hat and Psi_hat over time; true m and μ m g for reference."""
    fig, axes = plt.subplots(2, N_PSI, figsize=(18, 5.5), sharex=True)
    t = np.array([log.sim_time_s for log in run.coordinator])
    theta = np.array([log.theta_hat for log in run.coordinator]).reshape(-1, N_THETA)
    psi = np.array([log.psi_hat for log in run.coordinator]).reshape(-1, N_PSI)
    for k in range(N_PSI):
        if k < N_THETA:
            axes[0, k].plot(t, theta[:, k], color="tab:blue", label="estimate")
            axes[0, k].set_ylabel(f"Θ̂[{k}]: {THETA_LABELS[k]}")
        else:
            axes[0, k].set_visible(False)
        axes[1, k].plot(t, psi[:, k], color="tab:green", label="estimate")
        axes[1, k].set_ylabel(f"Ψ̂[{k}]: {PSI_LABELS[k]}")
        axes[1, k].set_xlabel("simulated time (s)")
    mass = true_mass(scenario, t)
    axes[0, 0].plot(t, mass, "k--", label="true mass (+ loads)")
    mu = np.array([scenario.friction_at(*log.measured_pose[:2]) or np.nan for log in run.coordinator])
    axes[1, 0].plot(t, mu * mass * GRAVITY_MPS2, "k--", label="true μ m g (μ under p)")
    axes[1, 0].legend(loc="best", fontsize=7)
    for ax in axes.flat:
        _draw_markers(ax, markers, legend=ax is axes[0, 0])
        ax.grid(True, alpha=0.3)
        ax.yaxis.label.set_size(8)
    axes[0, 0].legend(loc="best", fontsize=7)
    fig.suptitle(title)
    return _save(fig, path)


def plot_compare_errors(
    variants: Sequence[tuple[str, TrackingSeries]], markers: Sequence[Marker], path: Path, title: str
) -> Path:
    """Position and yaw error of several variants of one scenario, overlaid."""
    fig, (ax_p, ax_y) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    colors = plt.get_cmap("tab10")
    for j, (name, series) in enumerate(variants):
        ax_p.plot(series.t, series.position_error, color=colors(j), label=name)
        ax_y.plot(series.t, series.yaw_error, color=colors(j), label=name)
    ax_y.axhline(0.0, color="0.5", linewidth=0.8)
    return _finish_stacked(fig, ax_p, ax_y, markers, ERROR_LABELS, title, path)


def plot_compare_paths(
    scenario: Scenario, variants: Sequence[tuple[str, TrackingSeries]], path: Path, title: str
) -> Path:
    """The desired path and each variant's measured path of p, from above."""
    fig, ax = plt.subplots(figsize=_top_view_size(variants[0][1]) if variants else (9, 6))
    colors = plt.get_cmap("tab10")
    if variants:
        q_d = variants[0][1].q_d
        ax.plot(q_d[:, 0], q_d[:, 1], "k--", linewidth=1.5, label="desired path of p")
    for j, (name, series) in enumerate(variants):
        ax.plot(series.q[:, 0], series.q[:, 1], color=colors(j), linewidth=2.0, label=name)
        if len(series.t):
            ax.add_patch(Polygon(_outline(scenario, series.q[-1]), closed=True, fill=False,
                                 edgecolor=colors(j), label=f"{name}: object at the end"))  # fmt: skip
    if variants and len(variants[0][1].t):
        ax.add_patch(Polygon(_outline(scenario, variants[0][1].q_d[-1]), closed=True, fill=False,
                             edgecolor="k", linestyle="--", label="desired object at the end"))  # fmt: skip
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)
