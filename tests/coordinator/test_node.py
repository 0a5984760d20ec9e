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
from coordinator.reports import object_state_is_sure
from protocol.codec import decode, encode
from protocol.keys import COORDINATOR_ID
from protocol.messages import Allocation, ObjectState, StepDone, WorldEvent, WorldTick
from protocol.scenario import load_task
from protocol.session import SessionOptions, open_session, reliable_publisher
from quadteam.team.launcher import free_tcp_port

from helpers.messages_examples import EXAMPLES

NAMESPACE = "qt_coord_node"


class ScriptedSimulator:
    """The simulator's side of the contract, driven by the test: token, world info, ticks and states."""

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
        self.pub_tick = reliable_publisher(self.session, k.tick)
        self.pub_object = reliable_publisher(self.session, k.object_state)
        self.pub_events = reliable_publisher(self.session, k.world_events)

    @staticmethod
    def _on(kind: type, into: queue.Queue) -> object:
        def callback(sample: zenoh.Sample) -> None:
            into.put(decode(sample.payload.to_bytes(), kind))

        return callback

    def put_tick(self, step: int, robots: tuple[str, ...] = (), reports_due: bool = True) -> None:
        tick = WorldTick(step=step, sim_time_s=0.002 * step, allocation_step=-1, robots=robots,
                         reports_due=reports_due)  # fmt: skip
        self.pub_tick.put(encode(tick))

    def put_status(self, robot_id: str, step: int) -> None:
        status = dataclasses.replace(EXAMPLES["agent_status"], robot_id=robot_id, step=step)
        reliable_publisher(self.session, self.keys.agent_status(robot_id)).put(encode(status))

    def put_object(self, step: int) -> None:
        zero = (0.0, 0.0, 0.0)
        state = ObjectState(step=step, sim_time_s=0.002 * step, pose=zero, velocity=zero)
        self.pub_object.put(encode(state))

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
    node = CoordinatorNode(load_task("push_line"), PlannerConfig(), options, config)
    thread = threading.Thread(target=node.run, daemon=True)
    thread.start()
    assert sim.coordinator_alive.wait(20), "the coordinator never declared its token"
    return node, thread


def test_step_0_is_planned_when_its_tick_is_handled_before_its_object_state(
    simulator: ScriptedSimulator,
) -> None:
    """Each subscription calls back on its own thread: the tick may be handled before the object's state that
    was put ahead of it. The plan must not depend on which thread ran first (a lockstep run diverged so)."""
    node, thread = _start_coordinator(simulator)
    try:
        simulator.put_tick(0)
        time.sleep(0.3)  # the coordinator's loop has the tick long before the state
        simulator.put_object(0)
        answer = simulator.answers.get(timeout=20)
        assert (answer.step, answer.allocation_step) == (0, 0)
        assert simulator.allocations.get(timeout=5).step == 0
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
        simulator.put_object(0)
        simulator.put_tick(0, robots=("r1",), reports_due=False)
        for step in range(1, 6):
            simulator.put_object(step)
            simulator.put_tick(step, robots=("r1",), reports_due=step == 4)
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
        for step in range(6):
            simulator.put_object(step)
            simulator.put_tick(step, robots=("r1",), reports_due=False)
        assert _answers_until(simulator, 5)[-1].allocation_step == 5
    finally:
        simulator.end_run()
        thread.join(20)
        node.close()
    assert node.counters["missing_reports"] == 0  # it did not wait out the report timeout for one


def test_a_coordinator_started_mid_run_plans_from_the_tick_after_its_first() -> None:
    assert object_state_is_sure(0, first_tick_step=0)
    assert not object_state_is_sure(40, first_tick_step=40)
    assert object_state_is_sure(45, first_tick_step=40)
    assert not object_state_is_sure(35, first_tick_step=40)


def test_in_real_time_a_plan_waits_for_no_report_and_answers_no_barrier(
    realtime_simulator: ScriptedSimulator,
) -> None:
    sim = realtime_simulator
    node, thread = _start_coordinator(sim)  # a report timeout of 10 s: a plan that waited would show
    try:
        started = time.monotonic()
        for step in range(4):
            sim.put_object(step)
            sim.put_tick(step, robots=("r1",))
        assert sim.allocations.get(timeout=5).step < 5  # r1 never reported: planned without it
        assert time.monotonic() - started < 5.0
        sim.put_status("r1", 3)
        time.sleep(0.3)
        for steps in (range(4, 8), range(8, 13)):  # the second comes in a burst, as after a stall
            for step in steps:
                sim.put_object(step)
                sim.put_tick(step, robots=("r1",))
            time.sleep(0.3)
        allocations = [sim.allocations.get(timeout=5), sim.allocations.get(timeout=5)]
        assert [a.step // 5 for a in allocations] == [1, 2]  # once per period of 5 ticks, at its newest tick
        assert [r.robot_id for r in allocations[0].robots] == ["r1"]  # with its newest report (step 3)
    finally:
        sim.end_run()
        thread.join(20)
        node.close()
    assert sim.answers.empty()
    assert node.counters["missing_reports"] == 1 and node.counters["stale_reports"] == 1  # 3 at 10-12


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
