"""The A1 agent's own work per decision, in instructions: record a push, replay its inputs under callgrind.

    python scripts/agent_cost.py record /tmp/push.pkl    # the bench's 15 N push, every decision's inputs
    valgrind --tool=callgrind --callgrind-out-file=/tmp/cg.%p \
        python scripts/agent_cost.py replay /tmp/push.pkl [--taus /tmp/taus.pkl]

``replay`` runs a fresh A1Behaviour over the recorded RobotState/ObjectState of each decision (the A1 decides
at 250 Hz; open loop: the inputs are the recording's whatever the behaviour decides, so every variant of the
code sees the same inputs), signing and encoding each decision as the agent's node does. Between ``--from``
and ``--to`` (decisions 750-1050 by default, 3.0-4.2 s: approach, engage and push, start-up left out) it asks
callgrind for a dump (``CALLGRIND_DUMP_STATS_AT``, through a tiny helper compiled with the machine's C
compiler, a no-op outside valgrind), so the dump named ``ticks`` holds exactly those decisions'
instructions. Without a C compiler it prints CPU times only.
"""

from __future__ import annotations

import argparse
import ctypes
import pickle
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

_MARK_C = r"""
#include <valgrind/callgrind.h>
void mark(const char *label) { CALLGRIND_DUMP_STATS_AT(label); }
"""


def callgrind_mark() -> ctypes.CDLL | None:
    """A helper whose ``mark(b"label")`` makes callgrind dump its counts since the last mark (None: no cc)."""
    out = Path(tempfile.gettempdir()) / "quadteam_cgmark.so"
    if not out.exists():
        src = out.with_suffix(".c")
        src.write_text(_MARK_C)
        try:
            subprocess.run(["cc", "-O2", "-shared", "-fPIC", "-o", str(out), str(src)], check=True)
        except (OSError, subprocess.CalledProcessError):
            return None
    lib = ctypes.CDLL(str(out))
    lib.mark.argtypes = [ctypes.c_char_p]
    return lib


def record(path: Path, seconds: float = 4.4) -> None:
    """The bench's push (quadteam.bench.mpc.push) with each tick's inputs kept: pickled to ``path``."""
    from protocol.codec import encode
    from protocol.command_mac import CommandKey
    from quadteam.bench.mpc import _spawn, flat_world, push_allocation
    from robot_agent.a1.behaviour import A1, A1Behaviour
    from robot_agent.behaviour import decides_at, next_decision

    sim = flat_world()
    reply = _spawn(sim)
    info = sim.world_info()
    key = CommandKey.from_hex(reply.command_key)
    behaviour = A1Behaviour(info, reply)
    allocation = push_allocation(15.0)
    ticks = []
    every = A1.control_every(sim.control_period_s)
    for step in range(round(seconds / sim.control_period_s)):
        if decides_at(step, 0, every):  # the A1 decides at its control rate; its motors hold the command
            state, obj = sim.robot_state("r1"), sim.object_state()
            ticks.append((state, obj))
            d = behaviour.update(state, obj, allocation, every * sim.control_period_s)
            command = key.sign(robot_id="r1", step=step, next_step=next_decision(step, every), q=d.q, dq=d.dq,
                               kp=d.kp, kd=d.kd, tau=d.tau)  # fmt: skip
            encode(command)
            sim.apply_command(command)
        sim.advance()
    path.write_bytes(pickle.dumps((info, reply, allocation, every * sim.control_period_s, ticks)))


def replay(path: Path, start: int, stop: int, sign: bool = True) -> list[tuple[float, ...]]:
    """Run the agent over the recorded ticks [0, stop); callgrind dumps ``ticks`` for [start, stop).

    ``sign``: sign and encode each decision as the node does (without: the behaviour alone)."""
    from protocol.codec import encode
    from protocol.command_mac import CommandKey
    from robot_agent.a1.behaviour import A1Behaviour

    info, reply, allocation, dt_s, ticks = pickle.loads(path.read_bytes())
    mark = callgrind_mark()
    key = CommandKey.from_hex(reply.command_key)
    behaviour = A1Behaviour(info, reply)
    behaviour_cpu, agent_cpu, taus = [], [], []
    for step, (state, obj) in enumerate(ticks[:stop]):
        if step == start and mark is not None:
            mark.mark(b"startup")
        t0 = time.process_time()
        d = behaviour.update(state, obj, allocation, dt_s)
        t1 = time.process_time()
        if sign:
            encode(key.sign(robot_id="r1", step=step, next_step=step + 1, q=d.q, dq=d.dq, kp=d.kp, kd=d.kd,
                            tau=d.tau))  # fmt: skip
        t2 = time.process_time()
        if step >= start:
            behaviour_cpu.append(t1 - t0)
            agent_cpu.append(t2 - t0)
        taus.append(d.tau)  # converted after the measured ticks
    if mark is not None:
        mark.mark(b"ticks")
    print(f"decisions {start}-{stop}: behaviour {1e6 * np.mean(behaviour_cpu):.0f} us, "
          f"own work {1e6 * np.mean(agent_cpu):.0f} us per decision (CPU, mean)")  # fmt: skip
    return [tuple(np.asarray(tau, float).tolist()) for tau in taus]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="verb", required=True)
    rec = sub.add_parser("record")
    rec.add_argument("path", type=Path)
    rep = sub.add_parser("replay")
    rep.add_argument("path", type=Path)
    rep.add_argument("--from", dest="start", type=int, default=750)
    rep.add_argument("--to", dest="stop", type=int, default=1050)
    rep.add_argument("--taus", type=Path, help="write every tick's tau here (to compare two runs)")
    rep.add_argument("--no-sign", action="store_true", help="the behaviour alone, no signing or encoding")
    args = parser.parse_args()
    if args.verb == "record":
        record(args.path)
    else:
        taus = replay(args.path, args.start, args.stop, sign=not args.no_sign)
        if args.taus:
            args.taus.write_bytes(pickle.dumps(taus))


if __name__ == "__main__":
    main()
