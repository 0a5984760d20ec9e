"""Whether a run had its team: one with no robot at its end, or none of its scenario's initial robots, failed.

Such a run still has figures (the object's path, unpushed), but they say nothing of the team: the report
says so at its top and ``quadteam run`` exits non-zero, naming the robots that never joined and why.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from protocol.messages import EventKind
from protocol.scenario import Scenario
from quadteam.report.metrics import RobotRecord


def never_joined_why(events: Sequence[Mapping[str, Any]]) -> dict[str, str]:
    """Why the simulator did not spawn a robot, by robot id, from the run's ``robot_dropped`` events that
    name a robot it stopped waiting for before spawning it."""
    return {
        e["subject"]: e["detail"]
        for e in events
        if e["kind"] == EventKind.ROBOT_DROPPED and str(e["detail"]).startswith("not waited for")
    }


def team_shortfall(
    scenario: Scenario,
    robots: Sequence[RobotRecord],
    events: Sequence[Mapping[str, Any]] = (),
    why: Mapping[str, str] | None = None,
) -> str | None:
    """One line saying why the run failed for want of its team, or None when it had one.

    ``robots``: who joined (and left) the run; ``events``: its events (``metrics.events``); ``why``: what the
    launcher knows of a robot's agent (it died, its last error), which comes first.
    """
    joined = {r.id for r in robots if r.joined_at is not None}
    at_end = [r.id for r in robots if r.joined_at is not None and r.left_at is None]
    initial = [r.id for r in scenario.robots if r.join_at_s == 0.0]
    if at_end and any(r in joined for r in initial):
        return None
    reasons = {**never_joined_why(events), **(why or {})}
    never = [r.id for r in scenario.robots if r.id not in joined]
    named = "; ".join(f"{r} ({reasons.get(r, 'its agent never asked to be spawned')})" for r in never)
    if not joined:
        return f"no robot joined the run: {named}"
    if not at_end:
        line = f"no robot was left at the end of the run ({', '.join(sorted(joined))} left)"
        return f"{line}; never joined: {named}" if never else line
    return f"none of the scenario's initial robots ({', '.join(initial)}) joined: {named}"
