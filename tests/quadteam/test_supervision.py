"""Supervising a launched team: what fails a run, and when the watch ends (fake processes, none started)."""

from __future__ import annotations

from collections.abc import Iterator
from types import SimpleNamespace
from typing import Any

from quadteam.team.supervision import Supervisor


class _Popen:
    """A process whose ``poll`` gives None for its first ``alive_polls`` calls, then ``code``."""

    def __init__(self, alive_polls: int, code: int) -> None:
        self._polls: Iterator[int] = iter(range(10**9))
        self.alive_polls, self.code = alive_polls, code
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if next(self._polls) < self.alive_polls:
            return None
        self.returncode = self.code
        return self.code


def _process(name: str, alive_polls: int, code: int) -> Any:
    return SimpleNamespace(spec=SimpleNamespace(name=name), popen=_Popen(alive_polls, code), log_path="x.log",
                           tail=lambda n=20: f"the end of {name}'s log")  # fmt: skip


def test_a_run_whose_simulator_ends_cleanly_has_no_failure_and_sees_every_check_between() -> None:
    simulator = _process("simulator", alive_polls=3, code=0)
    team = SimpleNamespace(processes=[simulator, _process("agent-r1", alive_polls=10**6, code=0)])
    calls: list[int] = []
    assert Supervisor(team).watch(simulator, lambda: calls.append(1), period_s=0.0) is None
    assert calls  # the checks between ran while the simulator did


def test_an_essential_process_that_dies_fails_the_run_naming_it() -> None:
    simulator = _process("simulator", alive_polls=10**6, code=0)
    team = SimpleNamespace(processes=[simulator, _process("coordinator", alive_polls=2, code=3)])
    failure = Supervisor(team).watch(simulator, lambda: None, period_s=0.0)
    assert failure is not None and failure.startswith("coordinator exited with code 3")


def test_an_agent_that_dies_is_a_departure_not_a_failure() -> None:
    simulator = _process("simulator", alive_polls=5, code=0)
    team = SimpleNamespace(processes=[simulator, _process("agent-r2", alive_polls=1, code=1)])
    supervisor = Supervisor(team)
    assert supervisor.watch(simulator, lambda: None, period_s=0.0) is None
    assert [(d.name, d.exit_code) for d in supervisor.departures] == [("agent-r2", 1)]


def test_a_simulator_that_exits_non_zero_fails_the_run_and_a_stop_ends_the_watch_without_one() -> None:
    crashed = _process("simulator", alive_polls=2, code=1)
    failure = Supervisor(SimpleNamespace(processes=[crashed])).watch(crashed, lambda: None, period_s=0.0)
    assert failure is not None and failure.startswith("simulator exited with code 1")
    running = _process("simulator", alive_polls=10**6, code=0)
    team = SimpleNamespace(processes=[running])
    assert Supervisor(team).watch(running, lambda: None, stopped=lambda: True, period_s=0.0) is None
