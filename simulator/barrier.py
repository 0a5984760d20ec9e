"""The lockstep barrier: the simulator steps only once every live participant has answered the current tick.

A participant that misses the wall-clock deadline is counted and its last command held; after ``max_misses``
consecutive misses it is dropped from the barrier (it may come back by answering a later tick). A participant
still computing its answer says so (``Working``), and the deadline then runs from its newest word
(``TickDeadline``). Pure logic, no clocks or threads: the node tells it what happened and when.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable
from dataclasses import dataclass, field

from protocol.errors import FieldError


@dataclass(slots=True)
class Member:
    consecutive_misses: int = 0
    next_step: int = 0
    """the first tick this member must answer: a participant that acts every few ticks (the coordinator
    plans at 100 Hz of a 500 Hz clock) says in each answer when it answers next, and is not waited for
    in between"""
    spacing: int | None = None
    """how far ahead its last answer named ``next_step``: when it answers next, it names as far (None: it has
    not answered yet)"""


@dataclass(slots=True)
class Barrier:
    """Who the current tick waits for, and who has answered."""

    max_misses: int = 3
    members: dict[str, Member] = field(default_factory=dict)
    dropped: dict[str, str] = field(default_factory=dict)  # id -> reason
    step: int = -1
    missed_deadlines: int = 0
    _waiting: set[str] = field(default_factory=set)

    def __post_init__(self) -> None:
        if self.max_misses < 1:
            raise FieldError("max_misses", f"must be >= 1, got {self.max_misses}")

    def admit(self, participant: str) -> None:
        self.dropped.pop(participant, None)
        self.members.setdefault(participant, Member())

    def drop(self, participant: str, reason: str) -> None:
        if self.members.pop(participant, None) is not None:
            self.dropped[participant] = reason
        self._waiting.discard(participant)

    def open(self, step: int) -> None:
        """Start waiting for the answer to ``step`` of every member due to answer it."""
        self.step = step
        self._waiting = {p for p, m in self.members.items() if m.next_step <= step}

    def answer(self, participant: str, step: int, next_step: int | None = None) -> bool:
        """Record an answer; False if it is stale, from the future, or from a non-member.

        ``next_step``: the next tick the participant will answer (None: the next one, ``step + 1``).
        """
        member = self.members.get(participant)
        if member is None or step != self.step:
            return False
        member.consecutive_misses = 0
        member.next_step = max(step + 1, next_step if next_step is not None else step + 1)
        member.spacing = member.next_step - step
        self._waiting.discard(participant)
        return True

    def in_time(self) -> frozenset[str]:
        """Members that missed no deadline since their last answer: they answered the last tick they were
        asked, so whatever they published before answering it exists."""
        return frozenset(p for p, m in self.members.items() if m.consecutive_misses == 0)

    def next_answer(self, participant: str, step: int) -> int | None:
        """The tick ``participant`` answers after ``step``: the one it named; for one due at ``step`` itself,
        as far on as its last answer named (None: unknown, it has not answered yet, or is not a member)."""
        m = self.members.get(participant)
        if m is None:
            return None
        return m.next_step if m.next_step > step else (step + m.spacing if m.spacing is not None else None)

    def answers_after(self, step: int, exclude: Collection[str]) -> list[int | None]:
        """``next_answer`` of every member not in ``exclude`` (the robots: these are the planners)."""
        return [self.next_answer(p, step) for p in self.members if p not in exclude]

    def due(self, participant: str, step: int) -> bool:
        """Whether ``participant`` answers tick ``step``: it named that tick (or an earlier one), or it is not
        a member (it has not joined yet, or was dropped and may come back by answering)."""
        member = self.members.get(participant)
        return member is None or member.next_step <= step

    @property
    def complete(self) -> bool:
        return not self._waiting

    @property
    def waiting(self) -> frozenset[str]:
        return frozenset(self._waiting)

    def expire(self) -> tuple[list[str], list[str]]:
        """The deadline passed: count a miss for everyone still waited for; returns (missed, dropped)."""
        missed = sorted(self._waiting)
        dropped = []
        for participant in missed:
            member = self.members[participant]
            member.consecutive_misses += 1
            self.missed_deadlines += 1
            if member.consecutive_misses >= self.max_misses:
                dropped.append(participant)
                self.drop(participant, f"missed {member.consecutive_misses} deadlines in a row")
        self._waiting.clear()
        return missed, dropped


@dataclass(slots=True)
class TickDeadline:
    """When the wait for one tick's answers ends (wall s, monotonic): ``deadline_s`` after the tick opened
    at ``opened_s``, or after the newest word from a participant still waited for that it is working on its
    answer, whichever is later; never later than ``max_working_s`` after the tick opened (a computation
    that never ends)."""

    opened_s: float
    deadline_s: float
    max_working_s: float
    last_word_s: float | None = None

    def working(self, now_s: float) -> None:
        """A participant the tick waits for said at ``now_s`` that it is still working on its answer."""
        self.last_word_s = now_s if self.last_word_s is None else max(self.last_word_s, now_s)

    @property
    def ends_s(self) -> float:
        start = self.opened_s if self.last_word_s is None else max(self.opened_s, self.last_word_s)
        return min(start + self.deadline_s, self.opened_s + max(self.max_working_s, self.deadline_s))


REPORT_RATE_HZ = 100.0
"""the least rate of the robots' reports (simulated time), for those who watch the run: the coordinator's"""


def reports_due(step: int, robot_next: int | None, every: int, planners_next: Iterable[int | None]) -> bool:
    """Whether a robot answering tick ``step`` of a lockstep run, and next ``robot_next`` (None: not known),
    reports (AgentStatus) at it (``WorldTick.reporting``).

    ``planners_next``: the tick each planner answers after ``step`` (``Barrier.answers_after``; None: not
    known). A planner answering tick ``n`` plans from each robot's report of the last tick it answered before
    ``n``: so a robot reports when a plan falls after this tick and no later than its next, and also when
    one of the 100 Hz samples of those who watch (one tick in ``every``) does. Between them nobody reads a
    report, and not sending it spares the robot a message to every reader (the coordinator plans at 100 Hz
    of a 500 Hz clock).
    """
    if robot_next is None:
        return True
    samples = robot_next // every > step // every
    return samples or any(n is None or step < n <= robot_next for n in planners_next)


def readmissible(answer_step: int, current_step: int, window_steps: int) -> bool:
    """Whether an answer to ``answer_step`` from a participant dropped from the barrier re-admits it, at
    ``current_step``: any tick of the last ``window_steps``.

    Not only an answer to the current tick: once dropped, the barrier no longer waits for it, so over a slow
    link (a partition healing) its answers always come a few ticks late; waiting for it again from the next
    tick on is what lets it catch up. An answer from the future is not believed.
    """
    return current_step - window_steps <= answer_step <= current_step
