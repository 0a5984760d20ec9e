"""What the coordinator plans a tick with: which robot reports (the report book), and in real time when it
plans (pure; the node adds the locking).

At tick ``step`` the coordinator wants each robot's report of the last tick it answered before ``step``
(``step - 1`` for a robot that answers every tick; one deciding at 250 Hz of a 500 Hz clock answers every
other one): the node waits for those its plan tick lists as reported, at the steps it names. A robot listed
recently but not by this tick, or whose report does not come, is planned for with its newest report when
that is at most ``max_age_steps`` old, without waiting for it; older than that, it is not planned for (its
allocation then ramps out). A robot that left the world is never planned for again.

Whether a message has arrived *yet* is a race: every decision here is made from the plan ticks seen, in
order, and then the node waits for what is sure to come.

In real time there is no barrier and ticks may be skipped, so nothing is waited for: the coordinator plans
once per planning period at the newest tick it has (``RealtimePlans``), with each robot's newest report
within the age bound (``ReportBook.newest``).
"""

from __future__ import annotations

from dataclasses import dataclass

from protocol.messages import AgentStatus


class RealtimePlans:
    """When a real-time coordinator plans: at the first tick it sees of each planning period (every
    ``decimation`` ticks), which is the newest tick it has. One that fell behind plans at once at the newest
    tick and counts the periods that had no plan. Pure: the node tells it each tick it handles."""

    def __init__(self, decimation: int) -> None:
        if decimation < 1:
            raise ValueError(f"decimation must be >= 1, got {decimation}")
        self.decimation = decimation
        self.last_planned: int | None = None
        self.skipped = 0
        """planning periods that had no plan (the loop was busy through all of them)"""

    def due(self, step: int) -> bool:
        """Whether tick ``step`` (the newest seen) is to be planned at."""
        return self.last_planned is None or step // self.decimation > self.last_planned // self.decimation

    def planned(self, step: int) -> int:
        """A plan was made at tick ``step``: the ticks since the previous plan (``decimation`` for the first),
        the time step of the planner's rate limits and adaptive law."""
        previous, self.last_planned = self.last_planned, step
        if previous is None:
            return self.decimation
        self.skipped += max(0, step // self.decimation - previous // self.decimation - 1)
        return step - previous


@dataclass(frozen=True, slots=True)
class Selection:
    """The reports to plan a tick with, sorted by robot id, and how many were older than wanted."""

    reports: tuple[AgentStatus, ...]
    older_used: int
    missing: tuple[str, ...]
    """robots the tick listed whose wanted report has not come"""


class ReportBook:
    """Each robot's recent reports by step, and the newest tick that listed it."""

    def __init__(self, max_age_steps: int) -> None:
        self.max_age_steps = max_age_steps
        self._reports: dict[str, dict[int, AgentStatus]] = {}
        self._last_listed: dict[str, int] = {}

    def add(self, status: AgentStatus) -> None:
        self._reports.setdefault(status.robot_id, {})[status.step] = status

    def listed(self, step: int, robots: tuple[str, ...]) -> None:
        """Tick ``step`` listed ``robots`` (the ones the barrier waits for)."""
        self._last_listed.update(dict.fromkeys(robots, step))

    def left(self, robot_id: str) -> None:
        """``robot_id`` left the world: never plan for it again."""
        self._last_listed.pop(robot_id, None)

    def has(self, robot_id: str, step: int) -> bool:
        return step in self._reports.get(robot_id, {})

    def missing(self, wanted: dict[str, int]) -> tuple[str, ...]:
        """The robots of ``wanted`` (robot -> the step of the report a plan waits for) whose report has not
        come."""
        return tuple(r for r, s in wanted.items() if not self.has(r, s))

    def ready(self, wanted: dict[str, int]) -> bool:
        """Whether every robot of ``wanted`` has sent the report of the step it names."""
        return not self.missing(wanted)

    def select(self, step: int, wanted: dict[str, int]) -> Selection:
        """The reports for tick ``step`` (module docstring): each robot's of ``wanted`` at the step named,
        then forget what no later tick needs."""
        recent = [
            r for r, s in self._last_listed.items() if r not in wanted and step - s <= self.max_age_steps
        ]
        reports, older = [], 0
        for robot_id in sorted((*wanted, *recent)):
            history = self._reports.get(robot_id, {})
            status = history.get(wanted.get(robot_id, step - 1))
            if status is None and history and step - 1 - max(history) <= self.max_age_steps:
                status, older = history[max(history)], older + 1
            if status is not None:
                reports.append(status)
        missing = self.missing(wanted)
        oldest_wanted = min(wanted.values(), default=step - 1)
        for history in self._reports.values():  # what is older than this tick's is never needed again
            newest = max(history, default=None)
            for s in [s for s in history if s < oldest_wanted and s != newest]:
                del history[s]
        return Selection(tuple(reports), older, missing)

    def newest(self, step: int, robots: tuple[str, ...], stale_after: int) -> Selection:
        """The reports for tick ``step`` in real time, waiting for none: each robot's newest report at most
        ``max_age_steps`` older than ``step - 1``, for the robots listed by this tick or recently (as
        ``select``); then only each robot's newest is kept.

        ``older_used``: reports used that are ``stale_after`` or more steps older than ``step - 1`` (a
        real-time agent reports once per planning period, so a fresh one is younger than a period);
        ``missing``: robots listed by this tick with no report young enough (not planned for).
        """
        wanted = step - 1
        recent = [r for r, s in self._last_listed.items() if step - s <= self.max_age_steps]
        reports, older, missing = [], 0, []
        for robot_id in sorted({*robots, *recent}):
            history = self._reports.get(robot_id, {})
            newest = max(history, default=None)
            if newest is not None and wanted - newest <= self.max_age_steps:
                reports.append(history[newest])
                older += wanted - newest >= stale_after
            elif robot_id in robots:
                missing.append(robot_id)
        for history in self._reports.values():
            newest = max(history, default=None)
            for s in [s for s in history if s != newest]:
                del history[s]
        return Selection(tuple(reports), older, tuple(missing))
