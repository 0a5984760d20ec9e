"""Which process of a launched team may die without failing the run.

The simulator and the coordinator are essential: without them there is no run. An agent is not: its robot
leaves the world when its liveliness token goes, the others carry on, and the run reports the departure.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from quadteam.report.metrics import write_json
from quadteam.team.launcher import Launched, Team

log = logging.getLogger("quadteam")

ESSENTIAL = ("simulator", "coordinator")
"""names of the processes whose failure fails the run"""


@dataclass(frozen=True, slots=True)
class Departure:
    """An agent process that exited with a non-zero code while the run went on."""

    name: str
    exit_code: int


@dataclass(slots=True)
class Supervisor:
    """Watches a team: reports the first essential failure, logs each agent that dies once."""

    team: Team
    departures: list[Departure] = field(default_factory=list)

    def fatal(self) -> Launched | None:
        """The first essential process that exited non-zero; logs agents that died since the last call."""
        for p in self.team.processes:
            code = p.popen.poll()
            if code in (None, 0):
                continue
            if p.spec.name in ESSENTIAL:
                return p
            if all(d.name != p.spec.name for d in self.departures):
                self.departures.append(Departure(p.spec.name, code))
                log.warning(
                    "%s exited with code %d; the run goes on without it:\n%s", p.spec.name, code, p.tail(4)
                )
        return None

    def watch(
        self,
        simulator: Launched,
        every: Callable[[], None],
        stopped: Callable[[], bool] = lambda: False,
        period_s: float = 0.1,
    ) -> str | None:
        """Watch the run until the simulator exits or ``stopped()``, calling ``every`` each ``period_s``.

        Returns what fails the run (an essential process died, or the simulator exited non-zero), or None.
        """
        while simulator.popen.poll() is None and not stopped():
            if (bad := self.fatal()) is not None:
                return self.failure(bad)
            every()
            time.sleep(period_s)
        if simulator.popen.returncode not in (None, 0):
            return self.failure(simulator)  # the others exit because it went: not news
        return None

    def failure(self, launched: Launched) -> str:
        """The message that fails the run because ``launched`` (an essential process) exited."""
        return (
            f"{launched.spec.name} exited with code {launched.popen.returncode}: "
            f"the run cannot go on without it; the end of its log ({launched.log_path}):\n{launched.tail()}"
        )

    def add_to_metrics(self, metrics_path: Path) -> None:
        """Add the departures to ``metrics.json`` as ``departed_processes`` (only the launcher knows them)."""
        data = json.loads(metrics_path.read_text())
        data["departed_processes"] = [{"name": d.name, "exit_code": d.exit_code} for d in self.departures]
        write_json(metrics_path, data)
