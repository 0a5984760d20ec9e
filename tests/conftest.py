import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from quadteam.launcher import Team

# the shared test helpers (messages_examples, driver) live next to the tests
sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture
def team(tmp_path: Path) -> Iterator[Team]:
    """A team of processes a test starts, stopped after it; none may be left running (a file's own ``team``
    fixture, where it has one, takes its place)."""
    team = Team(tmp_path / "logs")
    yield team
    team.stop(grace_s=3.0)
    assert all(p.popen.poll() is not None for p in team.processes)
