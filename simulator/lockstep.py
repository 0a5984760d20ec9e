"""How a lockstep tick orders the physics and the robots' decisions.

At tick k the simulator publishes the world's state S_k and waits for every robot's command C_k, computed from
S_k. The two orders differ in which command drives the physics from S_k to S_{k+1}:

- ``STRICT``: C_k itself. The simulator waits for C_k, then steps, so a tick costs the sum of the chain
  (states out, the slowest decision, commands in, physics) and no two processes work at the same time.
- ``PIPELINED``: C_{k-1}, held since the previous tick. The simulator steps while the robots decide C_k, which
  then drives S_{k+1} -> S_{k+2}: one control period (2 ms) of actuation delay, as a real A1 has between its
  controller and its motor boards. A tick costs about its slowest participant, not the sum of the chain.

Both are deterministic: the command a step uses is named by the order, never by what has arrived. Neither lets
a robot see a state before the simulator has made it.
"""

from __future__ import annotations

import argparse
from enum import StrEnum


class Lockstep(StrEnum):
    """The order of a lockstep tick (``quadteam sim --lockstep``)."""

    STRICT = "strict"
    PIPELINED = "pipelined"

    @property
    def delay_ticks(self) -> int:
        """Control periods between the state a command is computed from and the step it drives first."""
        return 1 if self is Lockstep.PIPELINED else 0

    @property
    def steps_before_barrier(self) -> bool:
        """Whether the simulator steps the world after publishing a tick and before waiting for its answers
        (with the commands of the previous tick), rather than after the answers (with this tick's)."""
        return self is Lockstep.PIPELINED


DEFAULT_LOCKSTEP = Lockstep.STRICT
"""strict: on two cores shared by every process of a team the overlap has no idle core to use, and makes no
steady difference (docs/performance.md); strict has no actuation delay"""


def add_lockstep_arg(parser: argparse.ArgumentParser) -> None:
    """The ``--lockstep`` flag, as every command that starts a lockstep run takes it."""
    parser.add_argument(
        "--lockstep",
        type=Lockstep,
        choices=list(Lockstep),
        default=DEFAULT_LOCKSTEP,
        help="order of a lockstep tick: strict, or pipelined (the world steps while the robots decide; one "
        "tick of actuation delay) (default: %(default)s)",
    )
