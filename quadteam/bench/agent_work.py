"""The A1 agent's own work per control tick: what its loop computes between reading a tick's inputs and
putting its command (``robot_agent/node.py``), without the messaging.

One A1 pushes a 4 kg box through its whole behaviour (approach, engage, push) in-process, as in ``mpc.py``;
each tick's decision, the signing of its command and the command's encoding are timed together in CPU time
(``time.process_time``: only this process's work counts, not what else the machine runs).
"""

from __future__ import annotations

import time

from protocol.codec import encode
from protocol.command_mac import CommandKey
from protocol.messages import SpawnRequest
from quadteam.bench.mpc import PUSH_FORCE_N, START, flat_world, push_allocation
from quadteam.bench.stats import Percentiles
from robot_agent.kinds import robot_kind


def agent_work(seconds: float) -> Percentiles:
    """Per control tick of ``seconds`` of a push, the A1 agent's decision, signing and encoding, ms of CPU."""
    sim = flat_world()
    kind = robot_kind("a1")
    reply = sim.add_robot(
        SpawnRequest(robot_id="r1", kind="a1", mjcf=kind.mjcf(), initial_pose=START, at_step=0)
    )
    key = CommandKey.from_hex(reply.command_key)
    behaviour = kind.behaviour(sim.world_info(), reply)
    allocation = push_allocation(PUSH_FORCE_N)
    work_s = []
    for step in range(round(seconds / sim.control_period_s)):
        state, obj = sim.robot_state("r1"), sim.object_state()
        start = time.process_time()
        d = behaviour.update(state, obj, allocation, sim.control_period_s)
        command = key.sign(robot_id="r1", step=step, q=d.q, dq=d.dq, kp=d.kp, kd=d.kd, tau=d.tau)
        payload = encode(command)
        work_s.append(time.process_time() - start)
        sim.apply_command(command)
        sim.advance()
        del payload
    return Percentiles.of(work_s)
