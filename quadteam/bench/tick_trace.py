"""Where a lockstep tick's wall time goes: a traced run's phases (``protocol.tick_trace``), lined up per step.

Each phase's figure is its median moment, in ms after the simulator started building that tick's states,
over the steady ticks (the first and last ``EDGE_TICKS`` are left out). Where several processes note a phase
(one per agent, one per command), the last one counts: the barrier waits for the slowest. Planning ticks
(those the coordinator plans at) are shown apart from the others, which it does not answer.
"""

from __future__ import annotations

import os
import tempfile
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from protocol.errors import FieldError
from protocol.tick_trace import ENV, Phase
from quadteam.bench.lockstep import BenchResult, run_lockstep

EDGE_TICKS = 100
"""ticks left out at each end: start-up and the last ones meet cold caches and the run's end"""


@dataclass(frozen=True, slots=True)
class TickPhases:
    """The median moment of each phase after the tick's PUBLISH (ms), and the tick's period, for one kind of
    tick."""

    ticks: int
    offsets_ms: dict[Phase, float]
    period_ms: float

    def to_json(self) -> dict[str, object]:
        return {"ticks": self.ticks, "period_ms": round(self.period_ms, 3),
                "phases_ms": {p.value: round(v, 3) for p, v in self.offsets_ms.items()}}  # fmt: skip


def read_notes(folder: Path) -> dict[int, dict[Phase, int]]:
    """Every step's phases: the latest moment (ns) each was noted at, over the processes' files."""
    steps: dict[int, dict[Phase, int]] = defaultdict(dict)
    for path in sorted(folder.glob("*.txt")):
        for number, line in enumerate(path.read_text().splitlines(), 1):
            try:
                t, phase, step = line.split()
                moment, at = int(t), Phase(phase)
                seen = steps[int(step)]
            except ValueError:
                raise FieldError(f"{path}:{number}", f"not a tick trace note: {line!r}") from None
            seen[at] = max(seen.get(at, moment), moment)
    return dict(steps)


def tick_phases(steps: dict[int, dict[Phase, int]]) -> dict[str, TickPhases]:
    """The plain and the planning ticks' phases (see the module docstring)."""
    numbers = sorted(s for s in steps if Phase.PUBLISH in steps[s] and Phase.PUBLISH in steps.get(s + 1, {}))
    steady = numbers[EDGE_TICKS:-EDGE_TICKS] if len(numbers) > 3 * EDGE_TICKS else numbers
    kinds = {"plain": [s for s in steady if Phase.PLANNED not in steps[s]],
             "planning": [s for s in steady if Phase.PLANNED in steps[s]]}  # fmt: skip
    out = {}
    for name, chosen in kinds.items():
        if not chosen:
            continue
        start = {s: steps[s][Phase.PUBLISH] for s in chosen}
        offsets = {}
        for phase in Phase:
            late = [(steps[s][phase] - start[s]) / 1e6 for s in chosen if phase in steps[s]]
            if late:
                offsets[phase] = float(np.median(late))
        period = float(np.median([(steps[s + 1][Phase.PUBLISH] - start[s]) / 1e6 for s in chosen]))
        out[name] = TickPhases(len(chosen), offsets, period)
    return out


def traced_run(
    kind: str, robots: int, duration_s: float, out: Path
) -> tuple[BenchResult, dict[str, TickPhases]]:
    """One lockstep run of the bench world with tracing on in every process it starts; its tick phases."""
    with tempfile.TemporaryDirectory() as folder:
        before = os.environ.get(ENV)
        os.environ[ENV] = folder  # the launcher passes its environment on to the team
        try:
            result = run_lockstep(kind, robots, duration_s, out)
        finally:
            if before is None:
                os.environ.pop(ENV, None)
            else:
                os.environ[ENV] = before
        return result, tick_phases(read_notes(Path(folder)))


def format_tick_phases(phases: dict[str, TickPhases]) -> str:
    """A markdown table: one row per phase, one column per kind of tick."""
    names = list(phases)
    header = "| phase | " + " | ".join(f"{n} ticks ({phases[n].ticks}), ms" for n in names) + " |"
    lines = [header, "|---|" + "---|" * len(names)]
    for phase in Phase:
        cells = [f"{phases[n].offsets_ms[phase]:.3f}" if phase in phases[n].offsets_ms else "" for n in names]
        lines.append(f"| {phase.value} | " + " | ".join(cells) + " |")
    lines.append("| next tick's sim_publish (the period) | " +
                 " | ".join(f"{phases[n].period_ms:.3f}" for n in names) + " |")  # fmt: skip
    return "\n".join(lines)
