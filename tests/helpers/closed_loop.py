"""Levels 1-3 in one process, without Zenoh: the simulator's world, pusher behaviours and the planner.

The same data flows as over the wire (object state at p, robot states, agent reports, allocations) at the same
rates (the pushers at their control rate, the coordinator every 5 ticks), so the control laws can be checked
quickly.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from coordinator.planner import Planner, PlannerConfig, RobotReport
from protocol.command_mac import CommandKey
from protocol.messages import CoordinatorLog, SpawnRequest
from protocol.scenario import Scenario
from protocol.trajectory import Trajectory
from robot_agent.behaviour import decides_at, next_decision
from robot_agent.pusher.behaviour import PUSHER
from simulator.simulation import Simulation
from simulator.world import OBJECT_BODY

COORDINATOR_DECIMATION = 5


@dataclass
class ClosedLoopRun:
    """What a closed-loop run measured: the pose of p over time, the planner's logs, each robot's modes."""

    trajectory: Trajectory
    t: list[float] = field(default_factory=list)
    pose: list[tuple[float, ...]] = field(default_factory=list)
    logs: list[CoordinatorLog] = field(default_factory=list)
    modes: dict[str, list[str]] = field(default_factory=dict)
    approach_touches: list[tuple[float, str]] = field(default_factory=list)
    """(t, robot) whenever a robot touched the object while approaching (walking to a face), every 10 ticks"""
    obstacle_touches: list[tuple[float, str]] = field(default_factory=list)
    """(t, the robot or ``object``) whenever something touched an obstacle, every 10 ticks"""

    def errors(self, index: int) -> tuple[float, float]:
        """Position (m) and absolute yaw (rad) error at sample ``index``."""
        q, q_d = np.array(self.pose[index]), self.trajectory.sample(self.t[index]).q
        return float(np.hypot(*(q[:2] - q_d[:2]))), abs(math.remainder(q[2] - q_d[2], 2 * math.pi))

    def final_errors(self) -> tuple[float, float]:
        return self.errors(-1)

    def position_rmse(self) -> float:
        return float(np.sqrt(np.mean([self.errors(i)[0] ** 2 for i in range(0, len(self.t), 10)])))

    def contact_losses(self) -> int:
        """How many times a robot went from pushing to not pushing."""
        return sum(a == "push" and b != "push" for m in self.modes.values() for a, b in itertools.pairwise(m))


def run_closed_loop(
    scenario: Scenario, config: PlannerConfig, duration_s: float | None = None
) -> ClosedLoopRun:
    sim = Simulation(scenario)
    info = sim.world_info()
    behaviours, keys = {}, {}
    for robot in scenario.robots:
        request = SpawnRequest(robot_id=robot.id, kind="pusher", mjcf=PUSHER.mjcf(), initial_pose=robot.start,
                               at_step=0)  # fmt: skip
        reply = sim.add_robot(request)
        behaviours[robot.id] = PUSHER.behaviour(info, reply)
        keys[robot.id] = CommandKey.from_hex(reply.command_key)
    trajectory = Trajectory.from_spec(scenario.trajectory)
    planner = Planner(config, info.footprint_about_p, trajectory, duration_s or scenario.duration_s)
    run = ClosedLoopRun(trajectory, modes={r.id: [] for r in scenario.robots})
    reports: dict[str, RobotReport] = {}
    allocation = None
    dt_plan = COORDINATOR_DECIMATION * sim.control_period_s
    every = PUSHER.control_every(sim.control_period_s)
    decided: dict[str, int] = {}
    for step in range(round((duration_s or scenario.duration_s) / sim.control_period_s)):
        obj = sim.object_state()
        run.t.append(obj.sim_time_s)
        run.pose.append(obj.pose)
        if step % COORDINATOR_DECIMATION == 0:
            q, qd = np.array(obj.pose), np.array(obj.velocity)
            plan = planner.plan(step, obj.sim_time_s, q, qd, list(reports.values()), dt_plan)
            allocation = plan.allocation
            run.logs.append(plan.log)
        for robot in scenario.robots:
            if not decides_at(step, 0, every):
                continue  # its motors hold its last command, as the simulator's do between its ticks
            dt_s = (step - decided.get(robot.id, step - 1)) * sim.control_period_s
            decided[robot.id] = step
            mine = allocation.for_robot(robot.id) if allocation else None
            decision = behaviours[robot.id].update(sim.robot_state(robot.id), obj, mine, dt_s)
            run.modes[robot.id].append(decision.mode)
            pushing = decision.mode == "push"
            point = (float(decision.contact_point[0]), float(decision.contact_point[1]))
            reports[robot.id] = RobotReport(
                robot.id, robot.face, robot.offset_m, pushing, point, decision.force_limit_n
            )
            d = decision
            sim.apply_command(keys[robot.id].sign(robot_id=robot.id, step=step,
                                                  next_step=next_decision(step, every), q=d.q, dq=d.dq,
                                                  kp=d.kp, kd=d.kd, tau=d.tau))  # fmt: skip
        sim.advance()
        if step % 10 == 0:
            approaching = {r for r, m in run.modes.items() if m and m[-1] == "approach"}
            run.approach_touches += [(obj.sim_time_s, r) for r in sorted(touching_object(sim) & approaching)]
            run.obstacle_touches += [(obj.sim_time_s, who) for who in sorted(sim.obstacle_touches())]
    return run


def touching_object(sim: Simulation) -> set[str]:
    """The robots any of whose geoms touches the object's body now."""
    m, d = sim.model, sim.data
    obj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
    roots = {slot.root_body: robot_id for robot_id, slot in sim.robots.items()}
    touching = set()
    for k in range(d.ncon):
        a, b = (int(m.geom_bodyid[g]) for g in d.contact[k].geom)
        for mine, other in ((a, b), (b, a)):
            robot = roots.get(int(m.body_rootid[mine]))
            if robot is not None and other == obj:
                touching.add(robot)
    return touching
