"""The same team's compute gives the same bits whatever the heap layout of the process it runs in.

Each subprocess shifts its heap by a different amount (blocks kept alive before the run and between its
repetitions), then runs the first seconds of ``scenarios/ci/adaptive_drop.toml`` (three pushers: MuJoCo, the
pusher behaviours, the adaptive controller and the proxsuite allocation) in-process, and prints a hash of the
whole trajectory of p and of every allocation. With proxsuite's AVX2 build the QP answers follow the
alignment of its workspace and the runs end in up to four different states (``protocol/qp.py``).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "ci" / "adaptive_drop.toml"
DURATION_S = 8.0  # the runs first parted at 5.1 s
REPETITIONS = 3  # per process, each after a further shift

CHILD = r"""
import hashlib, sys
import numpy as np
shift, scenario_path = int(sys.argv[1]), sys.argv[2]
duration_s, repetitions = float(sys.argv[3]), int(sys.argv[4])
kept = [bytearray(8 * shift + 1), np.empty(shift % 61 + 1), [np.empty(i % 5 + 1) for i in range(shift % 29)]]
from helpers.closed_loop import run_closed_loop
from coordinator.planner import PlannerConfig
from protocol.scenario import load_scenario
scenario = load_scenario(scenario_path)
for rep in range(repetitions):
    kept.append([np.empty((shift * (rep + 3)) % 37 + 1) for _ in range(rep + 1)])
    run = run_closed_loop(scenario, PlannerConfig(), duration_s=duration_s)
    h = hashlib.sha256(np.array(run.pose).tobytes())
    for log in run.logs:
        h.update(np.array([*log.force_n, *log.offset_m], float).tobytes())
    print(h.hexdigest(), repr(run.pose[-1]), flush=True)
"""


def _run(shift: int) -> list[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "tests"), str(ROOT)])}
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(shift), str(SCENARIO), str(DURATION_S), str(REPETITIONS)],
        env=env, capture_output=True, text=True, timeout=300, check=True,
    )  # fmt: skip
    return out.stdout.splitlines()


def test_same_scenario_is_bit_identical_under_different_heap_layouts() -> None:
    runs = _run(0) + _run(12345)
    assert len(runs) == 2 * REPETITIONS
    assert len(set(runs)) == 1, "\n".join(runs)


def test_the_allocation_and_the_mpc_solve_with_proxsuites_scalar_build() -> None:
    code = (
        "import coordinator.allocation, robot_agent.a1.mpc, sys; from protocol.qp import loaded_build; "
        "builds = {m.split('.')[1] for m in sys.modules if m.startswith('proxsuite.proxsuite_')}; "
        "print(loaded_build(), *sorted(builds))"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["proxsuite_pywrap", "proxsuite_pywrap"]  # and no vectorized build loaded
