"""``quadteam runs``: the runs in ``runs/``, newest first, with their headline figures.

A run folder is one with a ``metrics.json`` (``quadteam run``, ``record``), a sweep folder one with a
``sweep.json``, a comparison folder one with a ``comparison.json`` (``quadteam compare``); anything else is
listed as having no report (a run still going, or one that failed before its report). ``runs/latest`` is a
symbolic link to the newest run that ``quadteam run`` started with its default output folder
(:func:`point_latest`).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

LATEST = "latest"


@dataclass(frozen=True, slots=True)
class RunEntry:
    """One folder of ``runs/`` and the line that describes it."""

    path: Path
    modified_s: float
    summary: str


def _figure(value: object, digits: int = 3) -> str:
    return f"{value:.{digits}f}" if isinstance(value, int | float) and math.isfinite(value) else "n/a"


COMPARISON = "comparison.json"
"""what ``quadteam compare`` writes last"""


def describe(folder: Path) -> str:
    """One line for a run, sweep or comparison folder; what is wrong when its report cannot be read."""
    metrics, sweep, comparison = folder / "metrics.json", folder / "sweep.json", folder / COMPARISON
    try:
        if metrics.is_file():
            m = json.loads(metrics.read_text())
            robots = m.get("variant", {}).get("robots", "?")
            final, rmse = _figure(m.get("final_position_error_m")), _figure(m.get("position_rmse_m"))
            return (
                f"{m.get('scenario', '?')}, {len(m.get('robots', []))} x {robots}, "
                f"{_figure(m.get('sim_time_s'), 1)} s: final error {final} m, RMSE {rmse} m, "
                f"RTF {_figure(m.get('real_time_factor'), 2)}"
            )
        if sweep.is_file():
            s = json.loads(sweep.read_text())
            rate = _figure(100 * s["success_rate"], 0)
            left = s.get("unfinished_seeds") or []
            stopped = f" (interrupted, {len(left)} not finished)" if left else ""
            return f"sweep of {len(s.get('scenarios', []))}{stopped}: success rate {rate} %"
        if comparison.is_file():
            variants = json.loads(comparison.read_text())
            return f"comparison of {len(variants)} variants: {', '.join(variants)}"
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        return f"unreadable report ({type(exc).__name__}: {exc})"
    return "no report (still running, or stopped before its report)"


def list_runs(root: Path) -> list[RunEntry]:
    """Every folder of ``root`` but ``latest``, newest first (by its report's time, else the folder's)."""
    if not root.is_dir():
        return []
    entries = []
    for folder in root.iterdir():
        if folder.name == LATEST or not folder.is_dir():
            continue
        reports = (folder / "metrics.json", folder / "sweep.json", folder / COMPARISON)
        stamped = next((f for f in reports if f.is_file()), folder)
        entries.append(RunEntry(folder, stamped.stat().st_mtime, describe(folder)))
    return sorted(entries, key=lambda e: e.modified_s, reverse=True)


def point_latest(run_dir: Path) -> None:
    """Make ``run_dir.parent / latest`` a link to ``run_dir`` (relative, replaced atomically)."""
    link = run_dir.parent / LATEST
    temporary = run_dir.parent / f".{LATEST}.{os.getpid()}"
    temporary.unlink(missing_ok=True)
    temporary.symlink_to(run_dir.name, target_is_directory=True)
    os.replace(temporary, link)
