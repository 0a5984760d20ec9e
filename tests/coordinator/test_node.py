"""coordinator.node against a scripted simulator on loopback: its plans do not depend on thread timing."""

from __future__ import annotations

import dataclasses
import queue
import threading
import time
from collections.abc import Iterator

import pytest
import zenoh

from coordinator.node import CoordinatorConfig, CoordinatorNode
from coordinator.planner import PlannerConfig
from protocol.codec import decode, encode
from protocol.keys import COORDINATOR_ID
from protocol.messages import Allocation, PlanTick, StepDone, WorldEvent
from protocol.scenario import load_task
from protocol.session import SessionOptions, open_session, reliable_publisher
from quadteam.team.launcher import free_tcp_port
from scenarios import builtin_path

from helpers.messages_examples import EXAMPLES

NAMESPACE = "qt_coord_node"


class ScriptedSimulator:
    """The simulator's side of the contract, driven by the test: token, world info, plan ticks, reports."""

    def __init__(self, endpoint: str, lockstep: bool = True) -> None:
        self.options = SessionOptions(listen=(endpoint,), namespace=NAMESPACE)
        self.keys = k = self.options.keys
        self.session = open_session(self.options)
        self.answers: queue.Queue[StepDone] = queue.Queue()
        self.allocations: queue.Queue[Allocation] = queue.Queue()
        self.coordinator_alive = threading.Event()
        info = encode(dataclasses.replace(EXAMPLES["world_info"], lockstep=lockstep))
        self._declared = [
            self.session.declare_queryable(k.world_info, lambda query: query.reply(k.world_info, info)),
            self.session.declare_subscriber(k.step_done(COORDINATOR_ID), self._on(StepDone, self.answers)),
            self.session.declare_subscriber(k.allocation, self._on(Allocation, self.allocations)),
            self.session.liveliness().declare_subscriber(
                k.node_alive(COORDINATOR_ID), lambda _sample: self.coordinator_alive.set(), history=True
            ),
        ]
        self._token = self.session.liveliness().declare_token(k.simulator_alive)
        self.pub_tick = reliable_publisher(self.session, k.plan_tick)
        self.pub_events = reliable_publisher(self.session, k.world_events)

    @staticmethod
    def _on(kind: type, into: queue.Queue) -> object:
        def callback(sample: zenoh.Sample) -> None:
            into.put(decode(sample.payload.to_bytes(), kind))

        return callback

    def put_tick(self, step: int, robots: tuple[str, ...] = (), reported: tuple[str, ...] = (),
                 pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:  # fmt: skip
        tick = PlanTick(step=step, sim_time_s=0.002 * step, allocation_step=-1, robots=robots,
                        reported=reported, report_steps=(step - 1,) * len(reported), pose=pose,
                        velocity=(0.0, 0.0, 0.0))  # fmt: skip
        self.pub_tick.put(encode(tick))

    def put_status(self, robot_id: str, step: int) -> None:
        status = dataclasses.replace(EXAMPLES["agent_status"], robot_id=robot_id, step=step)
        reliable_publisher(self.session, self.keys.agent_status(robot_id)).put(encode(status))

    def end_run(self) -> None:
        end = WorldEvent(step=0, sim_time_s=0.0, kind="run_end", subject="simulator", detail="test over")
        self.pub_events.put(encode(end))

    def close(self) -> None:
        self._token.undeclare()
        for declared in self._declared:
            declared.undeclare()
        self.session.close()


@pytest.fixture
def simulator() -> Iterator[ScriptedSimulator]:
    sim = ScriptedSimulator(f"tcp/127.0.0.1:{free_tcp_port()}")
    yield sim
    sim.close()


@pytest.fixture
def realtime_simulator() -> Iterator[ScriptedSimulator]:
    sim = ScriptedSimulator(f"tcp/127.0.0.1:{free_tcp_port()}", lockstep=False)
    yield sim
    sim.close()


def _start_coordinator(
    sim: ScriptedSimulator, report_timeout_s: float = 10.0
) -> tuple[CoordinatorNode, threading.Thread]:
    options = SessionOptions(connect=sim.options.listen, namespace=NAMESPACE)
    config = CoordinatorConfig(wait_timeout_s=20, report_timeout_s=report_timeout_s)
    node = CoordinatorNode(load_task(builtin_path("push_line")), PlannerConfig(), options, config)
    thread = threading.Thread(target=node.run, daemon=True)
    thread.start()
    assert sim.coordinator_alive.wait(20), "the coordinator never declared its token"
    return node, thread


def test_a_coordinator_started_mid_run_plans_its_first_plan_tick_from_the_state_it_carries(
    simulator: ScriptedSimulator,
) -> None:
    """The object's state comes in the plan tick itself: the first tick a coordinator sees, even mid-run, has
    what its plan needs, whatever came before it started listening."""
    node, thread = _start_coordinator(simulator)
    try:
        simulator.put_tick(40, pose=(0.3, 0.0, 0.0))
        answer = simulator.answers.get(timeout=20)
        assert (answer.step, answer.allocation_step, answer.next_step) == (40, 40, 45)
        assert simulator.allocations.get(timeout=5).step == 40
    finally:
        simulator.end_run()
        thread.join(20)
        node.close()
    assert not thread.is_alive()


def _answers_until(simulator: ScriptedSimulator, step: int) -> list[StepDone]:
    answers = [simulator.answers.get(timeout=20)]
    while answers[-1].step < step:
        answers.append(simulator.answers.get(timeout=20))
    return answers


def test_a_plan_waits_for_the_reports_the_previous_tick_asked_for(simulator: ScriptedSimulator) -> None:
    node, thread = _start_coordinator(simulator)
    try:
        simulator.put_tick(0, robots=("r1",))
        simulator.put_tick(5, robots=("r1",), reported=("r1",))
        assert _answers_until(simulator, 0)[-1].next_step == 5
        time.sleep(0.5)
        assert simulator.answers.empty(), "planned tick 5 without r1's report of tick 4"
        simulator.put_status("r1", 4)
        assert _answers_until(simulator, 5)[-1].allocation_step == 5
    finally:
        simulator.end_run()
        thread.join(20)
        node.close()
    assert node.counters["missing_reports"] == 0


def test_a_plan_does_not_wait_for_reports_the_previous_tick_did_not_ask_for(
    simulator: ScriptedSimulator,
) -> None:
    node, thread = _start_coordinator(simulator, report_timeout_s=2.0)
    try:
        simulator.put_tick(0, robots=("r1",))
        simulator.put_tick(5, robots=("r1",))
        assert _answers_until(simulator, 5)[-1].allocation_step == 5
    finally:
        simulator.end_run()
        thread.join(20)
        node.close()
    assert node.counters["missing_reports"] == 0  # it did not wait out the report timeout for one


def test_in_real_time_a_plan_waits_for_no_report_and_answers_no_barrier(
    realtime_simulator: ScriptedSimulator,
) -> None:
    sim = realtime_simulator
    node, thread = _start_coordinator(sim)  # a report timeout of 10 s: a plan that waited would show
    try:
        started = time.monotonic()
        sim.put_tick(0, robots=("r1",))
        assert sim.allocations.get(timeout=5).step == 0  # r1 never reported: planned without it
        assert time.monotonic() - started < 5.0
        sim.put_status("r1", 3)
        time.sleep(0.3)
        sim.put_tick(5, robots=("r1",))
        time.sleep(0.3)
        sim.put_tick(15, robots=("r1",))  # the plan tick of 10 never came (a stall): a period without a plan
        allocations = [sim.allocations.get(timeout=5), sim.allocations.get(timeout=5)]
        assert [a.step for a in allocations] == [5, 15]
        assert [r.robot_id for r in allocations[0].robots] == ["r1"]  # with its newest report (step 3)
    finally:
        sim.end_run()
        thread.join(20)
        node.close()
    assert sim.answers.empty()
    assert node.counters["missing_reports"] == 1 and node.counters["stale_reports"] == 1  # 3 at 15
    assert node.counters["skipped_plans"] == 1  # the period of tick 10


def test_a_wake_up_from_a_callback_after_the_coordinator_closed_is_not_an_error(
    simulator: ScriptedSimulator,
) -> None:
    """The run's end comes on a callback thread, which wakes the loop; the loop may have seen the end by
    another input first and closed its session."""
    node, thread = _start_coordinator(simulator)
    simulator.end_run()
    thread.join(20)
    node.close()
    node._wake()  # the run_end callback's wake-up, late
