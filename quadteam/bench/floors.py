"""What a lockstep team could reach at best on this machine: the physics alone, and the team's compute alone.

- ``physics_step``: MuJoCo's ``mj_step`` on the bench world with n A1s standing, nothing else;
- ``inprocess_team``: the same team as a lockstep run (the world, level 1 and 2 every ``decimation`` ticks,
  each robot's behaviour at its kind's control rate, the signed commands), in one process with no
  messaging: the floor a distributed run is compared with (``distributed_over_inprocess``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from coordinator.planner import Planner, PlannerConfig, RobotReport
from protocol.command_mac import CommandKey
from protocol.messages import AgentMode, SpawnRequest
from protocol.scenario import Scenario
from protocol.trajectory import Trajectory
from quadteam.bench.stats import Percentiles
from robot_agent.behaviour import Behaviour, decides_at, next_decision
from robot_agent.kinds import robot_kind
from simulator.simulation import Simulation

PLANNING_DECIMATION = 5
"""control ticks per coordinator plan: 100 Hz on the 500 Hz clock, as the coordinator runs it"""


@dataclass(frozen=True, slots=True)
class InProcessRun:
    """The team's compute over ``ticks`` control ticks in one process."""

    ticks: int
    sim_time_s: float
    wall_time_s: float

    @property
    def real_time_factor(self) -> float:
        return self.sim_time_s / max(self.wall_time_s, 1e-9)


def _spawned(scenario: Scenario, kind: str) -> tuple[Simulation, dict[str, Behaviour], dict[str, CommandKey]]:
    """``scenario``'s world with every robot spawned, each robot's behaviour and command key."""
    sim = Simulation(scenario)
    spec = robot_kind(kind)
    replies = {}
    for robot in scenario.robots:
        request = SpawnRequest(robot_id=robot.id, kind=kind, mjcf=spec.mjcf(), initial_pose=robot.start,
                               at_step=0)  # fmt: skip
        replies[robot.id] = sim.add_robot(request)
    info = sim.world_info()
    behaviours = {r: spec.behaviour(info, reply) for r, reply in replies.items()}
    return sim, behaviours, {r: CommandKey.from_hex(reply.command_key) for r, reply in replies.items()}


def physics_step(scenario: Scenario, kind: str, steps: int) -> Percentiles:
    """The time of one ``mj_step`` of ``scenario``'s world with its robots spawned, motors off."""
    sim, _, _ = _spawned(scenario, kind)
    model, data = sim.model, sim.data
    times = np.empty(steps)
    for i in range(steps):
        start = time.perf_counter()
        mujoco.mj_step(model, data)
        times[i] = time.perf_counter() - start
    return Percentiles.of(times)


def inprocess_team(scenario: Scenario, kind: str, duration_s: float) -> InProcessRun:
    """Run ``scenario``'s team for ``duration_s`` of simulated time in this process; its wall time."""
    sim, behaviours, keys = _spawned(scenario, kind)
    info = sim.world_info()
    planner = Planner(PlannerConfig(), info.footprint_about_p, Trajectory.from_spec(scenario.trajectory))
    faces = {r.id: (r.face, r.offset_m) for r in scenario.robots}
    width = robot_kind(kind).figures().width_m
    reports: dict[str, RobotReport] = {}
    allocation = None
    ticks = round(duration_s / sim.control_period_s)
    plan_dt_s = PLANNING_DECIMATION * sim.control_period_s
    every = robot_kind(kind).control_every(sim.control_period_s)
    decided: dict[str, int] = {}
    start = time.perf_counter()
    for step in range(ticks):
        obj = sim.object_state()
        if step % PLANNING_DECIMATION == 0:
            q, qd = np.array(obj.pose), np.array(obj.velocity)
            plan = planner.plan(step, obj.sim_time_s, q, qd, list(reports.values()), plan_dt_s)
            allocation = plan.allocation
        for robot_id, behaviour in behaviours.items():
            if not decides_at(step, 0, every):
                continue  # its motors hold its last command, as the simulator's do between its ticks
            dt_s = (step - decided.get(robot_id, step - 1)) * sim.control_period_s
            decided[robot_id] = step
            mine = allocation.for_robot(robot_id) if allocation is not None else None
            d = behaviour.update(sim.robot_state(robot_id), obj, mine, dt_s)
            sim.apply_command(keys[robot_id].sign(robot_id=robot_id, step=step,
                                                  next_step=next_decision(step, every), q=d.q, dq=d.dq,
                                                  kp=d.kp, kd=d.kd, tau=d.tau))  # fmt: skip
            face_name, offset = faces[robot_id]  # each plan reads the newest report, as the coordinator does
            point = (float(d.contact_point[0]), float(d.contact_point[1]))
            reports[robot_id] = RobotReport(robot_id, face_name, offset, d.mode == AgentMode.PUSH, point,
                                            d.force_limit_n, d.push_force_n, width)  # fmt: skip
        sim.advance()
    return InProcessRun(ticks, ticks * sim.control_period_s, time.perf_counter() - start)
