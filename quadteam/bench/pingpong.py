"""The lockstep round trip against a raw Zenoh ping-pong of the same bytes, between two processes.

One round trip of each kind, in turn, so that both meet the same machine:
- *lockstep*: what the simulator and an agent exchange each tick, through the project's own code: the
  simulator's side encodes an ObjectState, a RobotState and a WorldTick; the agent's side reads them in its
  loop from rings (``protocol.loop_channel``, as the agent does), decodes and checks them, builds a signed
  RobotCommand and publishes it, then an AgentStatus on the ticks that ask for reports (one in
  ``REPORT_EVERY``, as the coordinator's plans do); the simulator's side reads the command from its ring,
  decodes it and checks its MAC. No physics and no control: messaging alone.
- *raw*: one message of the first direction's bytes and one of the second's, echoed untouched.

``python -m quadteam.bench.pingpong --listen ENDPOINT`` is the echoing process; :func:`measure` starts it.
"""

from __future__ import annotations

import argparse
import logging
import queue
import socket
import subprocess
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass

import zenoh

from protocol.codec import decode, encode
from protocol.command_mac import CommandKey
from protocol.loop_channel import Alarm, LoopChannel
from protocol.messages import (
    AgentMode,
    AgentStatus,
    ObjectState,
    RobotCommand,
    RobotState,
    WorldTick,
)
from protocol.process import on_stop_signal
from protocol.session import SessionOptions, open_session, reliable_publisher
from quadteam.bench.stats import Percentiles
from quadteam.team.launcher import free_tcp_port

log = logging.getLogger("bench.pingpong")

NAMESPACE = "quadteam_bench"
ROBOT = "r1"
KEY = CommandKey.from_hex("5a" * 32)  # a bench's own key: nothing secret crosses here
JOINTS = 12
REPORT_EVERY = 5
"""ticks per report: the coordinator's 100 Hz on the 500 Hz clock (``simulator.barrier.reports_due``)"""
WARM_UP = 50
"""round trips left out of the figures: the first ones meet cold caches and links"""


@dataclass(frozen=True, slots=True)
class RoundTrips:
    lockstep: Percentiles
    raw: Percentiles
    lockstep_cpu: Percentiles
    """the CPU time this process (the simulator's side, every thread) spends on one lockstep round trip"""
    raw_cpu: Percentiles
    """the same for one raw round trip: what a message costs the two processes it goes between, the sending
    and the receiving taken together (the echo spends as much on the other two halves)"""
    bytes_out: int
    """what one lockstep tick sends to the agent (three messages), and the raw ping's size"""
    bytes_back: int
    """the command a tick gets back (and a status on one tick in ``REPORT_EVERY``)"""
    lost: int
    """round trips that got no answer within 2 s (the first ones, before the echo's subscriptions are live)"""

    @property
    def ratio(self) -> float:
        """lockstep over raw, medians"""
        return self.lockstep.median_ms / max(self.raw.median_ms, 1e-9)


def _tick_messages(step: int) -> tuple[bytes, bytes, bytes]:
    z = tuple(0.01 * i for i in range(JOINTS))
    obj = ObjectState(step=step, sim_time_s=0.002 * step, pose=(0.1, 0.2, 0.3), velocity=(0.0, 0.0, 0.0))
    state = RobotState(robot_id=ROBOT, step=step, sim_time_s=0.002 * step, base_position=(0.0, 0.0, 0.3),
                       base_quat=(1.0, 0.0, 0.0, 0.0), base_lin_vel=(0.0, 0.0, 0.0),
                       base_ang_vel=(0.0, 0.0, 0.0), joint_q=z, joint_dq=z, joint_tau=z,
                       foot_force=(1.0, 2.0, 3.0, 4.0), plate_force=(0.0, 0.0, 0.0))  # fmt: skip
    tick = WorldTick(step=step, previous_step=step - 1, sim_time_s=0.002 * step, allocation_step=-1,
                     robots=(ROBOT,),
                     reporting=(ROBOT,) if (step + 1) % REPORT_EVERY == 0 else ())  # fmt: skip
    return encode(obj), encode(state), encode(tick)


def _command(state: RobotState) -> bytes:
    return encode(KEY.sign(robot_id=ROBOT, step=state.step, next_step=state.step + 1, q=state.joint_q,
                           dq=state.joint_dq,
                           kp=(20.0,) * JOINTS, kd=(0.5,) * JOINTS, tau=state.joint_tau))  # fmt: skip


def _status(state: RobotState) -> bytes:
    return encode(AgentStatus(robot_id=ROBOT, step=state.step, mode=AgentMode.PUSH, in_contact=True,
                              contact_point=(0.0, 0.0), contact_normal=(1.0, 0.0), fallen=False, face="-x",
                              nominal_offset_m=0.0, force_limit_n=40.0, push_force_n=10.0,
                              width_m=0.3))  # fmt: skip


def lockstep_work(repeats: int) -> Percentiles:
    """The Python work on a lockstep round trip's path, in this process alone, without messaging: the
    simulator's side builds and encodes the tick's three messages, the agent's side decodes them and builds,
    signs and encodes its command, the simulator's side decodes the command and checks its MAC. The round
    trip cannot take less than a raw one plus this."""
    times = []
    for step in range(1, repeats + 1):
        start = time.perf_counter()
        obj, state, tick = _tick_messages(step)
        decode(obj, ObjectState), decode(tick, WorldTick)
        command = decode(_command(decode(state, RobotState)), RobotCommand)
        if not KEY.verifies(command):
            raise RuntimeError("the bench's own command failed its MAC")
        times.append(time.perf_counter() - start)
    return Percentiles.of(times[WARM_UP:])


def _key(*chunks: str) -> str:
    return "/".join((NAMESPACE, *chunks))


def echo(listen: str) -> int:
    """The agent's side: answer every lockstep tick, echo every raw ping, until SIGTERM or SIGINT."""
    stopped = threading.Event()
    session = open_session(SessionOptions(listen=(listen,), namespace=NAMESPACE), hub=True)
    counters: Counter[str] = Counter()
    ticks = LoopChannel(session, _key("tick"), WorldTick, 64, counters, log)
    states = LoopChannel(session, _key("state"), RobotState, 8, counters, log)
    objects = LoopChannel(session, _key("object"), ObjectState, 8, counters, log)

    def stop() -> None:
        stopped.set()
        ticks.wake()

    on_stop_signal(stop)
    pub_status = reliable_publisher(session, _key("status"))
    pub_cmd = reliable_publisher(session, _key("cmd"))
    pub_pong = reliable_publisher(session, _key("pong"))
    ping = session.declare_subscriber(_key("ping"), lambda s: pub_pong.put(s.payload.to_bytes()))
    try:
        state: RobotState | None = None
        while not stopped.is_set():
            got = ticks.wait()
            if not got:
                continue
            tick = got[-1]
            objects.poll()  # put before the tick, as states are: already in their rings (see LoopChannel)
            for newer in states.poll():
                state = newer
            if state is not None and state.step >= tick.step:
                pub_cmd.put(_command(state))
                if ROBOT in tick.reporting:
                    pub_status.put(_status(state))
    finally:
        for subscriber in (ping, ticks.subscriber, states.subscriber, objects.subscriber):
            subscriber.undeclare()
        session.close()
    return 0


def _wait_listening(port: int, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as sock:
            if sock.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise RuntimeError(f"the ping-pong echo did not listen on port {port} within {timeout_s:.0f} s")


def measure(round_trips: int) -> RoundTrips:
    """``round_trips`` of each kind, interleaved, after a warm-up; the echo runs in a process of its own."""
    port = free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    child = subprocess.Popen([sys.executable, "-m", "quadteam.bench.pingpong", "--listen", endpoint])
    try:
        _wait_listening(port, 30.0)
        session = open_session(SessionOptions(connect=(endpoint,), namespace=NAMESPACE))  # after the child
        try:
            return _measure(session, round_trips)
        finally:
            session.close()
    finally:
        child.terminate()
        try:
            child.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()


def _measure(session: zenoh.Session, round_trips: int) -> RoundTrips:
    pongs: queue.Queue[bytes] = queue.Queue()
    pubs = {name: reliable_publisher(session, _key(name)) for name in ("object", "state", "tick", "ping")}
    commands = LoopChannel(session, _key("cmd"), RobotCommand, 64, Counter(), log)
    alarm = Alarm(commands.wake)
    pong = session.declare_subscriber(_key("pong"), lambda sample: pongs.put(sample.payload.to_bytes()))
    try:
        out_len = sum(len(m) for m in _tick_messages(0))
        ping_back_len = len(_command(decode(_tick_messages(0)[1], RobotState)))
        lockstep: list[float] = []
        raw: list[float] = []
        lockstep_cpu: list[float] = []
        raw_cpu: list[float] = []
        lost = 0
        give_up = time.monotonic() + 60.0 + 0.05 * round_trips
        step = 0
        while len(lockstep) < round_trips and time.monotonic() < give_up:
            step += 1
            start, start_cpu = time.perf_counter(), time.process_time()
            for name, payload in zip(("object", "state", "tick"), _tick_messages(step), strict=True):
                pubs[name].put(payload)
            if not _await_command(commands, alarm, step, timeout_s=2.0):
                lost += 1  # before the echo's subscriptions are live, or lost on the way
                continue
            lockstep_s, lockstep_cpu_s = time.perf_counter() - start, time.process_time() - start_cpu
            start, start_cpu = time.perf_counter(), time.process_time()
            pubs["ping"].put(step.to_bytes(8, "little") + bytes(out_len - 8))
            if not _await_pong(pongs, step, timeout_s=2.0):
                lost += 1
                continue
            raw_s, raw_cpu_s = time.perf_counter() - start, time.process_time() - start_cpu
            if step > WARM_UP:
                lockstep.append(lockstep_s)
                raw.append(raw_s)
                lockstep_cpu.append(lockstep_cpu_s)
                raw_cpu.append(raw_cpu_s)
        if len(lockstep) < min(10, round_trips):
            raise RuntimeError(f"the ping-pong echo answered {len(lockstep)} of {step} round trips")
        return RoundTrips(Percentiles.of(lockstep), Percentiles.of(raw), Percentiles.of(lockstep_cpu),
                          Percentiles.of(raw_cpu), out_len, ping_back_len, lost)  # fmt: skip
    finally:
        alarm.close()
        for subscriber in (pong, commands.subscriber):
            subscriber.undeclare()
        for pub in pubs.values():
            pub.undeclare()


def _await_command(commands: LoopChannel[RobotCommand], alarm: Alarm, step: int, timeout_s: float) -> bool:
    """Wait for the command of ``step``, read by this loop as the simulator reads it; it must pass its MAC."""
    deadline = time.monotonic() + timeout_s
    alarm.set(deadline)
    while time.monotonic() < deadline:
        if any(command.step == step and KEY.verifies(command) for command in commands.wait()):
            return True
    return False


def _await_pong(pongs: queue.Queue[bytes], step: int, timeout_s: float) -> bool:
    """Wait for the raw echo of ``step``."""
    deadline = time.monotonic() + timeout_s
    while (remaining := deadline - time.monotonic()) > 0:
        try:
            payload = pongs.get(timeout=remaining)
        except queue.Empty:
            return False
        if payload[:8] == step.to_bytes(8, "little"):
            return True
    return False


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m quadteam.bench.pingpong", description=__doc__)
    parser.add_argument("--listen", required=True, help="the endpoint to listen on, e.g. tcp/127.0.0.1:7500")
    return echo(parser.parse_args(argv).listen)


if __name__ == "__main__":
    sys.exit(main())
