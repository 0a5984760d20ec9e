"""Which command drives which step of the world, in each lockstep order, over Zenoh with the real simulator.

The test process is the robot: it spawns a pusher and answers each state the simulator puts (every tick, or
every few ticks when it names a later next step) with a command that has no gains and a feed-forward force
that names its step. With kp = kd = 0 a motor applies exactly that force, and the state the simulator
publishes reports the force its last physics step applied (``joint_tau``): so each state says which command
drove the step that made it.
"""

from __future__ import annotations

import threading

import pytest

from protocol.codec import decode, encode
from protocol.command_mac import CommandKey
from protocol.messages import EventKind, RobotState, SpawnReply, SpawnRequest, WorldEvent
from protocol.session import open_session, reliable_publisher, wait_for_world
from robot_agent.behaviour import next_decision
from robot_agent.pusher.behaviour import PUSHER
from simulator.lockstep import Lockstep

from helpers.driver import TeamRun
from helpers.worlds import write_scenario

pytestmark = pytest.mark.system

RUN_S = 0.4
TICKS = 200  # of RUN_S at 2 ms


def _force_of(step: int) -> float:
    """The feed-forward force (N) the command answering tick ``step`` asks the x motor for: distinct for
    every step of the run, small enough to stay inside the motor's limit."""
    return 0.01 * (step + 1)


class ScriptedRobot:
    """Robot r1 played by the test: spawns, then answers each state with ``_force_of(step)`` on its x motor,
    naming as its next step the next of the ticks 1 + k * ``every``."""

    def __init__(self, team: TeamRun, every: int = 1) -> None:
        self.every = every
        self.missed_deadlines = 0
        self.keys = team.session_options().keys
        self.session = open_session(team.session_options())
        self.states: dict[int, RobotState] = {}
        self.ended = threading.Event()
        self._lock = threading.Lock()
        self._key: CommandKey | None = None
        self._joints = 0
        self._spawned = threading.Event()
        self._token = self.session.liveliness().declare_token(self.keys.robot_alive("r1"))
        self._pub = reliable_publisher(self.session, self.keys.robot_command("r1"))
        self._subs = [
            self.session.declare_subscriber(self.keys.robot_state("r1"), self._on_state),
            self.session.declare_subscriber(self.keys.world_events, self._on_event),
        ]

    def spawn(self, timeout_s: float = 60.0) -> SpawnReply:
        assert wait_for_world(self.session, self.keys, timeout_s, lambda: False) is not None, "no simulator"
        request = SpawnRequest(robot_id="r1", kind="pusher", mjcf=PUSHER.mjcf(),
                               initial_pose=(-1.3, 0.0, 0.0), at_step=0)  # fmt: skip
        for reply in self.session.get(self.keys.spawn, payload=encode(request), timeout=timeout_s):
            if reply.ok is not None:
                answer = decode(reply.ok.payload.to_bytes(), SpawnReply)
                assert answer.accepted, answer.reason
                with self._lock:
                    self._joints = len(answer.joint_names)
                    self._key = CommandKey.from_hex(answer.command_key)
                self._spawned.set()
                return answer
        raise AssertionError("no spawn reply")

    def _on_state(self, sample) -> None:
        state = decode(sample.payload.to_bytes(), RobotState)
        # the first state may overtake the spawn reply's handling: it is answered once the key is known
        if not self._spawned.wait(10.0):
            return
        with self._lock:
            self.states[state.step] = state
            key, n = self._key, self._joints
        assert key is not None
        zeros = (0.0,) * n
        tau = (_force_of(state.step), *zeros[1:])
        next_step = next_decision(state.step, self.every)
        self._pub.put(encode(key.sign(robot_id="r1", step=state.step, next_step=next_step, q=zeros, dq=zeros,
                                      kp=zeros, kd=zeros, tau=tau)))  # fmt: skip

    def _on_event(self, sample) -> None:
        event = decode(sample.payload.to_bytes(), WorldEvent)
        if event.kind == EventKind.RUN_END:
            self.ended.set()
        elif event.kind == EventKind.DEADLINE_MISSED:
            self.missed_deadlines += 1

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self._token.undeclare()
        self.session.close()


def _applied_forces(team: TeamRun, order: Lockstep, every: int = 1) -> dict[int, float]:
    """Each state's step -> the x force the physics step that made it applied (N), in a run in ``order``
    with the robot answering every ``every`` ticks; checks that the simulator put the robot's state on the
    ticks it answers and no other, and never waited for it in between."""
    team.simulator(write_scenario(team.tmp / "order.toml", RUN_S), f"--lockstep={order}")
    robot = ScriptedRobot(team, every)
    try:
        robot.spawn()
        assert robot.ended.wait(60.0), team.logs()
        assert set(team.wait_all().values()) == {0}, team.logs()
    finally:
        robot.close()
    answered = [0, *range(1, TICKS, every)]
    assert sorted(robot.states) == answered, "a state of every tick it answers, in order, and no other"
    assert robot.missed_deadlines == 0, "the barrier waited for it at a tick it did not answer"
    return {step: state.joint_tau[0] for step, state in robot.states.items()}


@pytest.mark.parametrize("order", list(Lockstep))
def test_the_command_answering_tick_k_drives_the_step_its_order_names_and_no_other(
    team: TeamRun, order: Lockstep
) -> None:
    applied = _applied_forces(team, order)
    delay = order.delay_ticks
    # the state of step s was made by the step from s - 1, driven by the answer to tick s - 1 - delay
    first = 1 + delay
    assert all(applied[s] == 0.0 for s in range(first)), "before its first command a motor applies nothing"
    for step in range(first, TICKS):
        assert applied[step] == pytest.approx(_force_of(step - 1 - delay), abs=1e-12), (
            f"{order}: the step to {step} applied {applied[step]} N"
        )


@pytest.mark.parametrize("order", list(Lockstep))
def test_a_robot_answering_every_third_tick_has_its_command_held_until_its_next(
    team: TeamRun, order: Lockstep
) -> None:
    applied = _applied_forces(team, order, every=3)
    # its answers are at 0, 1, 4, 7, ...: the step to its tick s (from s - 1, a tick it did not answer) is
    # driven by its answer to s - 3 in either order, held for three steps (strict) or from one step on
    # (pipelined); the step to 1 by its first answer in strict order, by nothing in pipelined
    assert applied[1] == (_force_of(0) if order.delay_ticks == 0 else 0.0)
    for step in range(4, TICKS, 3):
        assert applied[step] == pytest.approx(_force_of(step - 3), abs=1e-12), f"{order}: the step to {step}"
