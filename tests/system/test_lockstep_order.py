"""Which command drives which step of the world, in each lockstep order, over Zenoh with the real simulator.

The test process is the robot: it spawns a pusher and answers every tick with a command that has no gains and
a feed-forward force that names its step. With kp = kd = 0 a motor applies exactly that force, and the state
the simulator publishes reports the force its last physics step applied (``joint_tau``): so each state says
which command drove the step that made it.
"""

from __future__ import annotations

import threading

import pytest

from protocol.codec import decode, encode
from protocol.command_mac import CommandKey
from protocol.messages import RobotState, SpawnReply, SpawnRequest, WorldEvent, WorldTick
from protocol.session import open_session, reliable_publisher, wait_for_world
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
    """Robot r1 played by the test: spawns, then answers each tick with ``_force_of(step)`` on its x motor."""

    def __init__(self, team: TeamRun) -> None:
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
            self.session.declare_subscriber(self.keys.tick, self._on_tick),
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
        with self._lock:
            self.states[state.step] = state

    def _on_tick(self, sample) -> None:
        tick = decode(sample.payload.to_bytes(), WorldTick)
        # the first tick may overtake the spawn reply's handling: it is answered once the key is known
        if not self._spawned.wait(10.0):
            return
        with self._lock:
            key, n = self._key, self._joints
        assert key is not None
        zeros = (0.0,) * n
        tau = (_force_of(tick.step), *zeros[1:])
        self._pub.put(encode(key.sign(robot_id="r1", step=tick.step, q=zeros, dq=zeros, kp=zeros, kd=zeros,
                                      tau=tau)))  # fmt: skip

    def _on_event(self, sample) -> None:
        if decode(sample.payload.to_bytes(), WorldEvent).kind == "run_end":
            self.ended.set()

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self._token.undeclare()
        self.session.close()


def _applied_forces(team: TeamRun, order: Lockstep) -> dict[int, float]:
    """Each state's step -> the x force the physics step that made it applied (N), in a run in ``order``."""
    team.simulator(write_scenario(team.tmp / "order.toml", RUN_S), f"--lockstep={order}")
    robot = ScriptedRobot(team)
    try:
        robot.spawn()
        assert robot.ended.wait(60.0), team.logs()
        assert set(team.wait_all(30.0).values()) == {0}, team.logs()
    finally:
        robot.close()
    assert sorted(robot.states) == list(range(TICKS)), "a state of every tick, in order"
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
