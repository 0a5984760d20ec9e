"""Test-side helpers for runs over Zenoh: a team of real processes, and a driver that acts as the allocator.

Everything runs on loopback with explicit endpoints and multicast off; ``TeamRun.stop`` leaves no process.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from protocol.codec import decode, encode
from protocol.keys import Keys
from protocol.messages import Allocation, Message, ObjectState, ProcessStats, StepDone, WorldEvent, WorldTick
from protocol.session import SessionOptions, open_session, reliable_publisher
from quadteam.team.launcher import Launched, ProcessSpec, Team, free_tcp_port

from helpers.progress import RunProgress


@dataclass
class TeamRun:
    """A simulator and agents started as OS processes, for one test."""

    tmp: Path
    namespace: str = "qt_test"
    endpoint: str = field(default_factory=lambda: f"tcp/127.0.0.1:{free_tcp_port()}")

    def __post_init__(self) -> None:
        self.tmp.mkdir(parents=True, exist_ok=True)
        self.team = Team(self.tmp / "logs")

    def simulator(self, scenario_path: Path, *extra: str) -> Launched:
        return self.team.start(
            ProcessSpec(
                "simulator",
                "simulator",
                (
                    str(scenario_path),
                    "--listen",
                    self.endpoint,
                    "--namespace",
                    self.namespace,
                    "--deadline",
                    "5",
                    "--startup-timeout",
                    "30",
                    *extra,
                ),
            )
        )

    def agent(self, robot_id: str, *extra: str) -> Launched:
        return self.team.start(
            ProcessSpec(
                f"agent-{robot_id}",
                "robot_agent",
                (
                    "--id",
                    robot_id,
                    "--connect",
                    self.endpoint,
                    "--namespace",
                    self.namespace,
                    "--wait-timeout",
                    "30",
                    "--robot",
                    "pusher",
                    *extra,
                ),
            )
        )

    def session_options(self) -> SessionOptions:
        return SessionOptions(connect=(self.endpoint,), namespace=self.namespace)

    def wait(self, launched: Launched) -> int | None:
        """``launched``'s exit code, waiting as long as the run moves (:mod:`helpers.progress`); None if the
        run stalls first. Call it once every process of the test is started."""
        with RunProgress(self.session_options()) as progress:
            return progress.wait(launched)

    def wait_all(self) -> dict[str, int | None]:
        """Every process's exit code, waiting as long as the run moves; None for one still running when the
        run stalled. Call it once every process of the test is started."""
        with RunProgress(self.session_options()) as progress:
            return {p.spec.name: progress.wait(p) for p in self.team.processes}

    def logs(self) -> str:
        return "\n".join(f"--- {p.spec.name}\n{p.tail(30)}" for p in self.team.processes)

    def stop(self) -> None:
        self.team.stop(grace_s=3.0)


class Driver:
    """A lockstep participant that publishes a fixed allocation at every tick and records what the team says.

    Every tick, as the coordinator does every few: agents go safe on an allocation older than 0.1 s.

    ``on_tick`` (optional) runs on each tick before the driver answers it, with the driver's session.
    """

    def __init__(
        self,
        options: SessionOptions,
        allocation: Allocation | None,
        on_tick: Callable[[Driver, WorldTick], None] | None = None,
        participant: str = "allocator",
    ) -> None:
        self.keys = Keys(options.namespace)
        self.allocation = allocation
        self.on_tick = on_tick
        self.participant = participant
        self.messages: list[tuple[str, Message]] = []
        self.ended = threading.Event()
        self._allocation_step = -1
        self._lock = threading.Lock()
        self.session = open_session(options)
        self._pub_allocation = reliable_publisher(self.session, self.keys.allocation)
        self._pub_done = reliable_publisher(self.session, self.keys.step_done(participant))
        self._subs = [
            self.session.declare_subscriber(self.keys.tick, self._on_tick),
            self.session.declare_subscriber(self.keys.object_state, self._on_message),
            self.session.declare_subscriber(self.keys.world_events, self._on_message),
            self.session.declare_subscriber(self.keys.all_stats, self._on_message),
        ]
        self._token = self.session.liveliness().declare_token(self.keys.node_alive(participant))

    def _on_message(self, sample: zenoh.Sample) -> None:
        message = decode(sample.payload.to_bytes())
        with self._lock:
            self.messages.append((str(sample.key_expr), message))
        if isinstance(message, WorldEvent) and message.kind == "run_end":
            self.ended.set()

    def _on_tick(self, sample: zenoh.Sample) -> None:
        tick = decode(sample.payload.to_bytes(), WorldTick)
        if self.on_tick is not None:
            self.on_tick(self, tick)
        if self.allocation is not None:
            stamped = Allocation(step=tick.step, sim_time_s=tick.sim_time_s, robots=self.allocation.robots)
            self._pub_allocation.put(encode(stamped))
            self._allocation_step = tick.step
        self._pub_done.put(
            encode(
                StepDone(
                    participant_id=self.participant,
                    step=tick.step,
                    allocation_step=self._allocation_step,
                    next_step=tick.step + 1,
                )
            )
        )

    def of_type(self, kind: type[Message]) -> list:
        with self._lock:
            return [m for _, m in self.messages if isinstance(m, kind)]

    def object_poses(self) -> list[tuple[float, ...]]:
        return [s.pose for s in self.of_type(ObjectState)]

    def stats(self, participant: str) -> dict[str, float]:
        found = [s for s in self.of_type(ProcessStats) if s.participant_id == participant]
        return found[-1].as_dict() if found else {}

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self._token.undeclare()
        self.session.close()
