"""What the whole-team tests share."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from helpers.driver import TeamRun


@pytest.fixture
def team(tmp_path: Path) -> Iterator[TeamRun]:
    """A team of processes for one test, every one of them gone once it is over."""
    run = TeamRun(tmp_path)
    yield run
    run.stop()
    assert all(p.popen.poll() is not None for p in run.team.processes)
