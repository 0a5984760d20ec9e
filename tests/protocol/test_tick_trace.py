"""Tick tracing: the phases noted by each process line up per step; off, it notes nothing."""

from __future__ import annotations

from pathlib import Path

import pytest

from protocol.errors import FieldError
from protocol.tick_trace import Phase, mark
from quadteam.bench.tick_trace import read_notes, tick_phases

MS = 1_000_000  # ns


def _write(folder: Path, name: str, notes: list[tuple[int, Phase, int]]) -> None:
    (folder / f"{name}.txt").write_text("".join(f"{t} {p.value} {s}\n" for t, p, s in notes))


def test_phases_line_up_per_step_the_slowest_agent_counts_and_planning_ticks_stand_apart(
    tmp_path: Path,
) -> None:
    sim, agents, coordinator = [], [], []
    for step in range(10):
        t0 = step * 3 * MS
        sim += [
            (t0, Phase.PUBLISH, step),
            (t0 + MS // 2, Phase.PUBLISHED, step),
            (t0 + 2 * MS, Phase.STEP, step),
        ]
        agents += [(t0 + MS, Phase.AGENT_DECIDED, step), (t0 + MS + MS // 4, Phase.AGENT_DECIDED, step)]
        if step % 5 == 0:
            coordinator.append((t0 + MS + MS // 2, Phase.PLANNED, step))
    _write(tmp_path, "1", sim)
    _write(tmp_path, "2", agents)
    _write(tmp_path, "3", coordinator)
    phases = tick_phases(read_notes(tmp_path))
    plain, planning = phases["plain"], phases["planning"]
    assert plain.ticks == 7 and planning.ticks == 2  # step 9 has no next tick: its period is unknown
    assert plain.offsets_ms[Phase.AGENT_DECIDED] == pytest.approx(1.25)  # the later of the two agents
    assert plain.offsets_ms[Phase.STEP] == pytest.approx(2.0) and plain.period_ms == pytest.approx(3.0)
    assert Phase.PLANNED not in plain.offsets_ms and planning.offsets_ms[Phase.PLANNED] == pytest.approx(1.5)


def test_a_line_that_is_not_a_note_is_named_with_its_file_and_line(tmp_path: Path) -> None:
    (tmp_path / "7.txt").write_text("1 sim_publish 0\n2 no_such_phase 0\n")
    with pytest.raises(FieldError, match=r"7.txt:2: not a tick trace note"):
        read_notes(tmp_path)


def test_mark_notes_nothing_when_tracing_is_off() -> None:
    from protocol import tick_trace

    assert tick_trace._TRACE.path is None  # the test run does not set QUADTEAM_TICK_TRACE
    mark(Phase.PUBLISH, 1)
    assert tick_trace._TRACE.notes == []
