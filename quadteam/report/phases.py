"""The phases of a run and the tracking figures in each: before and after a robot joins, and which terrain the
object and the robots' feet are on.

A terrain phase is a stretch of time during which the patch under the object's geometric centre and the
patches under the robots' bases do not change; it is named by their friction coefficients, e.g.
``object mu 0.8, feet mu 0.3`` (the paper's transition, the object on grass while the feet are still on
hardwood). Join phases are ``before r3 joins`` / ``after r3 joins``, plus the 5 s windows either side of the
join, which is what the paper's heavy-load finding compares.

Each phase also says how often the team pushed at its force limit: the fraction of the coordinator's ticks in
it at which every robot in contact was allocated its full force and the asked wrench was still out of reach
(the allocation's residual above the planner's tolerance).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from protocol.errors import FieldError
from protocol.messages import EventKind
from protocol.scenario import Scenario
from quadteam.recording.runlog import RunLog
from quadteam.report.metrics import TrackingSeries

JOIN_WINDOW_S = 5.0
OUT_OF_REACH_TOLERANCE = 0.1
"""the asked wrench is out of reach when the allocation's residual exceeds 10 % of it (+1 N)"""


@dataclass(frozen=True, slots=True)
class Phase:
    """The tracking figures over ``[start_s, end_s)`` of simulated time; ``kind`` is "join" or "terrain"."""

    name: str
    kind: str
    start_s: float
    end_s: float
    samples: int
    position_rmse_m: float
    mean_position_error_m: float
    max_position_error_m: float
    yaw_rmse_rad: float
    force_limited_fraction: float = math.nan
    """fraction of the coordinator's ticks in the phase at which every robot in contact was allocated its
    force limit and the asked wrench was still out of reach (allocation residual > 10 % of it + 1 N, the
    planner's test); NaN without coordinator ticks"""

    def __post_init__(self) -> None:
        if self.kind not in ("join", "terrain"):
            raise FieldError("kind", f"must be 'join' or 'terrain', got {self.kind!r}")
        if not self.end_s >= self.start_s:
            raise FieldError(f"phase {self.name!r}.end_s", f"{self.end_s} < start_s ({self.start_s})")

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def force_limited_fraction(run: RunLog, start_s: float, end_s: float) -> float:
    """The fraction of coordinator ticks in ``[start_s, end_s)`` at which the robots in contact (at least one)
    were all allocated their force limit (to within 1 %) and the asked wrench was still out of reach."""
    flags = []
    for log in run.coordinator:
        if not start_s <= log.sim_time_s < end_s:
            continue
        pushing = [
            f >= 0.99 * limit
            for f, limit, c in zip(log.force_n, log.force_limit_n, log.in_contact, strict=True)
            if c > 0.5
        ]
        at_limit = bool(pushing) and all(pushing)
        asked = float(np.linalg.norm(log.wrench))
        out_of_reach = float(np.linalg.norm(log.residual)) > OUT_OF_REACH_TOLERANCE * asked + 1.0
        flags.append(at_limit and out_of_reach)
    return float(np.mean(flags)) if flags else math.nan


def phase_of(
    name: str, kind: str, series: TrackingSeries, start_s: float, end_s: float, run: RunLog | None = None
) -> Phase:
    """The figures of ``series`` over ``[start_s, end_s)`` (the last sample counts when end_s is the end);
    with ``run``, also the fraction of its coordinator ticks there at the force limit."""
    last = (series.t == series.t[-1]) & (end_s >= series.t[-1])
    mask = (series.t >= start_s) & ((series.t < end_s) | last)
    pos, yaw = series.position_error[mask], series.yaw_error[mask]
    empty = not len(pos)
    return Phase(
        name=name,
        kind=kind,
        start_s=float(start_s),
        end_s=float(end_s),
        samples=int(mask.sum()),
        position_rmse_m=math.nan if empty else float(np.sqrt(np.mean(pos**2))),
        mean_position_error_m=math.nan if empty else float(np.mean(pos)),
        max_position_error_m=math.nan if empty else float(pos.max()),
        yaw_rmse_rad=math.nan if empty else float(np.sqrt(np.mean(yaw**2))),
        force_limited_fraction=math.nan if run is None else force_limited_fraction(run, start_s, end_s),
    )


def join_phases(series: TrackingSeries, run: RunLog) -> list[Phase]:
    """Before/after phases and 5 s windows for each robot that joined after the start."""
    if not len(series.t):
        return []
    t0, t_end = float(series.t[0]), float(series.t[-1])
    phases: list[Phase] = []
    seen: set[str] = set()
    for event in run.events:
        if event.kind != EventKind.ROBOT_JOINED or event.subject in seen or event.sim_time_s <= t0:
            continue
        seen.add(event.subject)
        t, rid = event.sim_time_s, event.subject
        window = JOIN_WINDOW_S
        phases += [
            phase_of(f"before {rid} joins", "join", series, t0, t, run),
            phase_of(f"after {rid} joins", "join", series, t, t_end, run),
            phase_of(f"{window:g} s before {rid} joins", "join", series, max(t0, t - window), t, run),
            phase_of(f"last {window:g} s ({rid} in)", "join", series, max(t, t_end - window), t_end, run),
        ]
    return phases


def terrain_labels(scenario: Scenario, series: TrackingSeries, run: RunLog) -> list[str]:
    """For each sample of ``series``: the friction under the object's centre and, if different, the feet's."""
    rx, ry = scenario.object.reference_point
    yaw = series.q[:, 2]
    # p = centre + R(yaw) r_p, so the centre is p - R(yaw) r_p
    cx = series.q[:, 0] - (np.cos(yaw) * rx - np.sin(yaw) * ry)
    cy = series.q[:, 1] - (np.sin(yaw) * rx + np.cos(yaw) * ry)
    feet: list[tuple[np.ndarray, np.ndarray]] = []
    for rid in run.robot_ids():
        robot = run.robot_series(rid)
        if len(robot.base_t):
            feet.append((robot.base_t, robot.base_xy))
    labels = []
    for i, t in enumerate(series.t):
        mu = scenario.friction_at(float(cx[i]), float(cy[i]))
        feet_mu = set()
        for base_t, base_xy in feet:
            k = int(np.searchsorted(base_t, t, side="right")) - 1
            if k >= 0 and t - base_t[k] < 0.5:  # a robot that has left no longer stands anywhere
                feet_mu.add(scenario.friction_at(float(base_xy[k, 0]), float(base_xy[k, 1])))
        label = f"{OBJECT_MU_LABEL}{_mu(mu)}"
        others = sorted((m for m in feet_mu if m != mu), key=lambda m: -1.0 if m is None else m)
        if others:
            label += ", feet mu " + "/".join(_mu(m) for m in others)
        labels.append(label)
    return labels


OBJECT_MU_LABEL = "object mu "
"""how a terrain label starts: ``object mu X[, feet mu Y]``"""


def _mu(mu: float | None) -> str:
    return "none" if mu is None else f"{mu:g}"


def object_mu(label: str) -> float:
    """The object's friction in a terrain label of :func:`terrain_labels` (NaN for none, or another label)."""
    try:
        return float(label.split(",")[0].removeprefix(OBJECT_MU_LABEL))
    except ValueError:
        return math.nan


def terrain_phases(scenario: Scenario, series: TrackingSeries, run: RunLog) -> list[Phase]:
    """One phase per stretch of constant terrain labels; none when the whole run is on one terrain."""
    if len(scenario.terrain) < 2 or not len(series.t):
        return []
    labels = terrain_labels(scenario, series, run)
    if len(set(labels)) < 2:
        return []
    bounds = [0] + [i for i in range(1, len(labels)) if labels[i] != labels[i - 1]] + [len(labels)]
    t_end = float(series.t[-1])
    phases = []
    for a, b in itertools.pairwise(bounds):
        end = float(series.t[b]) if b < len(labels) else t_end
        phases.append(phase_of(labels[a], "terrain", series, float(series.t[a]), end, run))
    return phases


def run_phases(scenario: Scenario, series: TrackingSeries, run: RunLog) -> list[Phase]:
    """Every phase of the run: joins first, then the terrain stretches in time order."""
    return join_phases(series, run) + terrain_phases(scenario, series, run)
