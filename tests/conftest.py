"""Fixtures shared by the tests: a team of processes stopped after each test, the markers' checks."""

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from quadteam.team.launcher import Team

# the shared test helpers are the package tests/helpers (import helpers.worlds, ...)
sys.path.insert(0, str(Path(__file__).parent))


class _NoProcess:
    def __init__(self, *args: object, **kwargs: object) -> None:
        raise RuntimeError(
            "this test starts a process: mark it @pytest.mark.system (or its module with pytestmark), so "
            "that the quick run (pytest -m 'not system') stays a run of unit tests"
        )


@pytest.fixture(autouse=True)
def _processes_only_in_system_tests(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    """A test not marked ``system`` may not start a process: the marker stays true as tests are added."""
    if request.node.get_closest_marker("system") is None:
        monkeypatch.setattr(subprocess, "Popen", _NoProcess)


@pytest.fixture
def team(tmp_path: Path) -> Iterator[Team]:
    """A team of processes a test starts, stopped after it; none may be left running (a file's own ``team``
    fixture, where it has one, takes its place)."""
    team = Team(tmp_path / "logs")
    yield team
    team.stop(grace_s=3.0)
    assert all(p.popen.poll() is not None for p in team.processes)
