"""coordinator.node against a scripted simulator on loopback: its plans do not depend on thread timing."""

from __future__ import annotations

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

    def __init__(self, endpoint: str) -> None:
        self.options = SessionOptions(listen=(endpoint,), namespace=NAMESPACE)
        self.keys = k = self.options.keys
        self.session = open_session(self.options)
        self.answers: queue.Queue[StepDone] = queue.Queue()
        self.allocations: queue.Queue[Allocation] = queue.Queue()
        self.coordinator_alive = threading.Event()
        info = encode(EXAMPLES["world_info"])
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

    def put_tick(self, step: int) -> None:
        tick = WorldTick(step=step, sim_time_s=0.002 * step, allocation_step=-1, robots=())
        self.pub_tick.put(encode(tick))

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


def _start_coordinator(sim: ScriptedSimulator) -> tuple[CoordinatorNode, threading.Thread]:
    options = SessionOptions(connect=sim.options.listen, namespace=NAMESPACE)
    config = CoordinatorConfig(wait_timeout_s=20)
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


def test_a_coordinator_started_mid_run_plans_from_the_tick_after_its_first() -> None:
    assert object_state_is_sure(0, first_tick_step=0)
    assert not object_state_is_sure(40, first_tick_step=40)
    assert object_state_is_sure(45, first_tick_step=40)
    assert not object_state_is_sure(35, first_tick_step=40)
