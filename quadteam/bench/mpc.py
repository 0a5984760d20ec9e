"""The MPC benchmark of ``quadteam bench``: one A1 in closed loop with the simulated world, in-process.

Three runs, ``duration`` s of simulated time each (the trot twice as long):
- standing: the largest horizontal drift of the trunk and its final height;
- trotting at 0.5 m/s while turning at 0.3 rad/s (a circle of radius v / rate): the velocity tracking error
  once the gait has settled, whether it fell, and every MPC update's time (building the condensed QP and
  solving it) with its breakdown; the standing run's MPC updates are timed too (all four feet in stance, the
  largest QP);
- pushing a 4 kg box on mu = 0.3 with 15 N through the whole behaviour (idle, approach, engage, push): each
  agent tick's wall time, and its CPU time (``time.process_time``) with and without building, signing and
  encoding the command, the agent's own work per tick. Mean and median both: every ``mpc_every``-th tick
  also solves the MPC, so the mean is what a tick costs on average.

Timings are wall-clock and sensitive to what else the machine runs, so the 1 minute load average is sampled
before and after each run and reported with them.
"""

from __future__ import annotations

import os
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from protocol.codec import encode
from protocol.command_mac import CommandKey
from protocol.errors import FieldError
from protocol.geometry import face
from protocol.messages import RobotAllocation, RobotCommand, SpawnReply, SpawnRequest
from protocol.scenario import parse_scenario
from quadteam.bench.stats import Percentiles
from robot_agent.a1.behaviour import A1, A1Behaviour
from robot_agent.a1.controller import A1Gains
from robot_agent.a1.description import a1_mjcf
from robot_agent.a1.kinematics import RobotModel
from robot_agent.a1.leg_control import LegCommand
from robot_agent.a1.locomotion import BaseCommand, Locomotion, stand_command, walk_command
from robot_agent.a1.mpc import MpcTiming
from robot_agent.behaviour import decides_at, next_decision
from simulator.simulation import Simulation

START = (-2.0, 0.5, 0.0)
"""the robot's spawn pose (x, y, yaw), 2 m behind the box's -x face"""
BOX_FOOTPRINT = (-0.4, 0.4, -0.3, 0.3)
"""the box's outline about its centre, m (x_min, x_max, y_min, y_max)"""
TROT_SPEED_MPS = 0.5
TURN_RATE_RADPS = 0.3
SETTLE_S = 2.0
"""the trot's first seconds (gait start, acceleration) are left out of the tracking error"""
PUSH_FORCE_N = 15.0
"""against the 4 kg box's 11.8 N of friction on mu = 0.3"""


def flat_world(mass_kg: float = 4.0, mu: float = 0.3) -> Simulation:
    """A box of ``mass_kg`` (0.8 x 0.6 x 0.4 m) at the origin, on flat ground of friction ``mu``."""
    return Simulation(parse_scenario({
        "name": "bench_mpc", "duration": 60.0, "seed": 0,
        "object": {"shape": "box", "size": [0.8, 0.6, 0.4], "mass": mass_kg, "com_offset": [0.0, 0.0],
                   "reference_point": [0.0, 0.0], "initial_pose": [0.0, 0.0, 0.0]},
        "terrain": [{"friction": mu, "region": [-20.0, 20.0, -20.0, 20.0]}],
        "trajectory": {"kind": "line", "points": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], "times": [0.0, 4.0]},
        "robot": [{"id": "r1", "face": "-x", "offset": 0.0, "start": list(START), "join_at": 0.0}],
    }))  # fmt: skip


def _send(sim: Simulation, key: CommandKey, step: int, c: LegCommand) -> None:
    sim.apply_command(key.sign(
        robot_id="r1", step=step, next_step=next_decision(step, _every(sim)), q=c.q, dq=c.dq, kp=c.kp,
        kd=c.kd, tau=c.tau,
    ))  # fmt: skip


def _every(sim: Simulation) -> int:
    """The world's ticks between two of the A1's decisions."""
    return A1.control_every(sim.control_period_s)


def _spawn(sim: Simulation) -> SpawnReply:
    return sim.add_robot(
        SpawnRequest(robot_id="r1", kind="a1", mjcf=a1_mjcf(), initial_pose=START, at_step=0)
    )


@dataclass(frozen=True, slots=True)
class WalkRun:
    """The locomotion layer alone under a base command."""

    rows: np.ndarray
    """(k, 10) per decision of the A1 (its control rate): t, x, y, z, roll, pitch, yaw, v_x, v_y, yaw rate
    (world frame)"""
    mpc: tuple[MpcTiming, ...]
    """every MPC update's timing"""


def walk(seconds: float, command: Callable[[float], BaseCommand], mu: float = 0.4) -> WalkRun:
    """Run the locomotion layer alone under ``command(t)`` for ``seconds`` of simulated time."""
    sim = flat_world(mu=mu)
    key = CommandKey.from_hex(_spawn(sim).command_key)
    model = RobotModel()
    loco = Locomotion(model.mass_kg, model.model.dof_damping[6:])
    rows, timings, seen = [], [], None
    every = _every(sim)
    for step in range(round(seconds / sim.control_period_s)):
        if not decides_at(step, 0, every):  # the motors hold the last command, as the simulator's do
            sim.advance()
            continue
        s = sim.robot_state("r1")
        q, dq = np.array(s.joint_q), np.array(s.joint_dq)
        body = model.update(np.array(s.base_position), np.array(s.base_quat), np.array(s.base_lin_vel),
                            np.array(s.base_ang_vel), q, dq)  # fmt: skip
        t = step * sim.control_period_s
        _send(sim, key, step, loco.update(body, q, dq, command(t), every * sim.control_period_s))
        if loco.last_solution is not seen:  # the MPC ran this tick
            seen = loco.last_solution
            timings.append(seen.timing)
        sim.advance()
        rows.append([t, *body.position, *body.rpy, *body.lin_vel[:2], body.ang_vel[2]])
    return WalkRun(np.array(rows), tuple(timings))


def push_allocation(force_n: float, offset_m: float = 0.0) -> RobotAllocation:
    """Push the box's -x face with ``force_n``, ``offset_m`` along the face from its middle."""
    f = face(BOX_FOOTPRINT, "-x")
    return RobotAllocation(robot_id="r1", active=True, face="-x", force_n=force_n,
                           direction_body=tuple(f.normal), contact_point_body=tuple(f.point(offset_m)),
                           contact_offset_m=offset_m)  # fmt: skip


@dataclass(frozen=True, slots=True)
class PushRun:
    """The whole A1 behaviour against the box."""

    sim: Simulation
    """the world at the end"""
    modes: tuple[str, ...]
    """the behaviour's mode at each control tick"""
    tick_s: tuple[float, ...]
    """each agent tick's wall time (A1Behaviour.update), s"""
    behaviour_cpu_s: tuple[float, ...]
    """each A1Behaviour.update's CPU time, s"""
    agent_cpu_s: tuple[float, ...]
    """each tick's CPU time for the behaviour, signing the command and encoding it, s"""
    press_n: tuple[float, ...]
    """the agent's filtered plate force at each control tick, N"""
    force_limit_n: tuple[float, ...]
    """the push force the agent reported it can give, at each control tick, N"""
    min_height_m: float
    """the trunk's lowest height over the run, m"""


def push(
    seconds: float,
    allocation: RobotAllocation | None,
    mass_kg: float = 4.0,
    mu: float = 0.3,
    delay_ticks: int = 0,
    realtime: bool = False,
) -> PushRun:
    """Run the registered A1 behaviour against a box of ``mass_kg`` under a fixed ``allocation``; each
    command acts from ``delay_ticks`` ticks after the tick it answers on (0: at once, as in strict lockstep;
    a real-time team's latency is a few ticks). ``realtime``: the behaviour is told the world runs in real
    time, as a real-time agent is."""
    if delay_ticks < 0:
        raise FieldError("delay_ticks", f"must be >= 0, got {delay_ticks}")
    sim = flat_world(mass_kg, mu)
    reply = _spawn(sim)
    key = CommandKey.from_hex(reply.command_key)
    behaviour = A1Behaviour(sim.world_info(lockstep=not realtime), reply)
    modes, ticks, cpu, agent_cpu, press, limits, height = [], [], [], [], [], [], np.inf
    every = _every(sim)
    sent: deque[tuple[int, RobotCommand]] = deque()  # (the tick it acts from, the command)
    for step in range(round(seconds / sim.control_period_s)):
        while sent and sent[0][0] <= step:
            sim.apply_command(sent.popleft()[1])
        if not decides_at(step, 0, every):  # the motors hold the last command, as the simulator's do
            sim.advance()
            continue
        state, obj = sim.robot_state("r1"), sim.object_state()
        height = min(height, state.base_position[2])
        start, start_cpu = time.perf_counter(), time.process_time()
        d = behaviour.update(state, obj, allocation, every * sim.control_period_s)
        decided, decided_cpu = time.perf_counter(), time.process_time()
        command = key.sign(robot_id="r1", step=step, next_step=next_decision(step, every), q=d.q, dq=d.dq,
                           kp=d.kp, kd=d.kd, tau=d.tau)  # fmt: skip
        encode(command)  # what the agent's node puts on the wire
        agent_cpu.append(time.process_time() - start_cpu)
        ticks.append(decided - start)
        cpu.append(decided_cpu - start_cpu)
        modes.append(d.mode)
        press.append(behaviour.controller.contact.press_n)
        limits.append(d.force_limit_n)
        if delay_ticks:
            sent.append((step + delay_ticks, command))
        else:
            sim.apply_command(command)
        sim.advance()
    return PushRun(sim, tuple(modes), tuple(ticks), tuple(cpu), tuple(agent_cpu), tuple(press), tuple(limits),
                   float(height))  # fmt: skip


def trot_turn(t: float) -> BaseCommand:
    """Trot forward at TROT_SPEED_MPS while turning at TURN_RATE_RADPS, from START: a circle."""
    yaw = TURN_RATE_RADPS * t
    radius = TROT_SPEED_MPS / TURN_RATE_RADPS
    position = np.array(START[:2]) + radius * np.array([np.sin(yaw), 1.0 - np.cos(yaw)])
    velocity = TROT_SPEED_MPS * np.array([np.cos(yaw), np.sin(yaw)])
    return walk_command(position, yaw, velocity, TURN_RATE_RADPS)


@dataclass(frozen=True, slots=True)
class MpcTimings:
    """An MPC update's time (model + condensing + QP) and its three parts."""

    updates: int
    total: Percentiles
    model: Percentiles
    condense: Percentiles
    qp: Percentiles

    @staticmethod
    def of(timings: tuple[MpcTiming, ...]) -> MpcTimings:
        t = np.array([(x.total_s, x.model_s, x.condense_s, x.qp_s) for x in timings])  # (k, 4)
        return MpcTimings(len(t), *(Percentiles.of(t[:, i]) for i in range(4)))


@dataclass(frozen=True, slots=True)
class MpcBench:
    """What the MPC case of ``quadteam bench`` measured."""

    stand_s: float
    stand_drift_m: float
    stand_height_m: float
    trot_s: float
    trot_speed_error_mean_mps: float
    """|v - v_des| (horizontal) after SETTLE_S, mean"""
    trot_speed_error_rms_mps: float
    trot_yaw_rate_mean_radps: float
    trot_min_height_m: float
    trot_fell: bool
    """the trunk went below the behaviour's fall height or tilted past its fall tilt"""
    mpc_trot: MpcTimings
    mpc_stand: MpcTimings
    push_s: float
    box_travel_m: float
    push_mode: str
    """the behaviour's mode at the end of the push run"""
    tick: Percentiles
    """the whole agent tick (A1Behaviour.update) over the push run, wall time"""
    behaviour_cpu: Percentiles
    """A1Behaviour.update's CPU time per tick over the push run"""
    agent_cpu: Percentiles
    """the agent's own work per tick: the behaviour, signing and encoding the command, CPU time over the push
    run"""
    load_1min: tuple[float, ...]
    """the 1 minute load average before the first run and after each"""


def _load() -> float:
    return os.getloadavg()[0]


def run_mpc_bench(duration_s: float = 10.0) -> MpcBench:
    """Stand and push for ``duration_s`` each, trot and turn for twice as long."""
    load = [_load()]
    stand = walk(duration_s, lambda t: stand_command(np.array(START[:2]), 0.0))
    load.append(_load())
    trot_s = 2.0 * duration_s
    trot = walk(trot_s, trot_turn)
    load.append(_load())
    pushed = push(duration_s, push_allocation(PUSH_FORCE_N))
    load.append(_load())
    rows = trot.rows
    late = rows[rows[:, 0] >= min(SETTLE_S, trot_s / 2)]
    heading = TURN_RATE_RADPS * late[:, 0]
    v_des = TROT_SPEED_MPS * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    err = np.linalg.norm(late[:, 7:9] - v_des, axis=1)
    gains = A1Gains()
    tilt = np.arccos(np.clip(np.cos(rows[:, 4]) * np.cos(rows[:, 5]), -1.0, 1.0))  # trunk z from vertical
    fell = bool(rows[:, 3].min() < gains.fall_height_m or tilt.max() > gains.fall_tilt_rad)
    box = pushed.sim.object_state().pose
    return MpcBench(
        stand_s=duration_s,
        stand_drift_m=float(np.linalg.norm(stand.rows[:, 1:3] - START[:2], axis=1).max()),
        stand_height_m=float(stand.rows[-1, 3]),
        trot_s=trot_s,
        trot_speed_error_mean_mps=float(err.mean()),
        trot_speed_error_rms_mps=float(np.sqrt(np.mean(err**2))),
        trot_yaw_rate_mean_radps=float(late[:, 9].mean()),
        trot_min_height_m=float(rows[:, 3].min()),
        trot_fell=fell,
        mpc_trot=MpcTimings.of(trot.mpc),
        mpc_stand=MpcTimings.of(stand.mpc),
        push_s=duration_s,
        box_travel_m=float(np.hypot(box[0], box[1])),
        push_mode=pushed.modes[-1],
        tick=Percentiles.of(np.array(pushed.tick_s)),
        behaviour_cpu=Percentiles.of(np.array(pushed.behaviour_cpu_s)),
        agent_cpu=Percentiles.of(np.array(pushed.agent_cpu_s)),
        load_1min=tuple(load),
    )


def _mpc_row(name: str, t: MpcTimings) -> str:
    return (f"| MPC update, {name} ({t.updates} updates) | {t.total}; model {t.model.median_ms:.3f} / "
            f"{t.model.p99_ms:.3f}, condensing {t.condense.median_ms:.3f} / {t.condense.p99_ms:.3f}, "
            f"QP {t.qp.median_ms:.3f} / {t.qp.p99_ms:.3f} (median / p99, ms) |")  # fmt: skip


def format_mpc_bench(b: MpcBench) -> str:
    """A markdown table of the results."""
    fall = "fell" if b.trot_fell else "no fall"
    loads = ", ".join(f"{x:.2f}" for x in b.load_1min)
    rows = [
        "| run | result |",
        "|---|---|",
        f"| standing {b.stand_s:g} s | drift {b.stand_drift_m * 1e3:.1f} mm, "
        f"trunk at {b.stand_height_m:.3f} m |",
        f"| trot {b.trot_s:g} s at {TROT_SPEED_MPS} m/s turning {TURN_RATE_RADPS} rad/s | velocity error "
        f"{b.trot_speed_error_mean_mps:.3f} m/s mean, {b.trot_speed_error_rms_mps:.3f} rms; yaw rate "
        f"{b.trot_yaw_rate_mean_radps:.3f} rad/s; lowest trunk {b.trot_min_height_m:.3f} m; {fall} |",
        _mpc_row("trot", b.mpc_trot),
        _mpc_row("standing", b.mpc_stand),
        f"| push {PUSH_FORCE_N:g} N on a 4 kg box, mu 0.3, {b.push_s:g} s | "
        f"box moved {b.box_travel_m:.2f} m, final mode {b.push_mode} |",
        f"| agent tick (A1Behaviour.update, push run) | {b.tick} |",
        f"| agent tick, CPU: behaviour / with signing and encoding the command | mean "
        f"{b.behaviour_cpu.mean_ms:.3f} ms, {b.behaviour_cpu} / mean {b.agent_cpu.mean_ms:.3f} ms, "
        f"{b.agent_cpu} |",
        f"| load average (1 min; before, after each run) | {loads} on {os.cpu_count()} cores |",
    ]
    return "\n".join(rows)
