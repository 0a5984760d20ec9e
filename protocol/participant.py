"""What every lockstep participant shares (the coordinator, each robot agent): the skeleton its node runs.

A participant opens its session, reads each tick's inputs in its own loop (``LoopChannel``), decodes and
counts what it receives, keeps the ticks it has not handled yet (``TickBacklog``), watches the simulator's
liveliness, asks for the world's description, publishes its counters and closes in order. The node
(``coordinator/node.py``, ``robot_agent/node.py``) adds only what is its own: its inputs, its loop and what
it answers.
"""

from __future__ import annotations

import logging
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable
from typing import Any, Generic, TypeVar

import zenoh

from protocol.codec import M, encode
from protocol.faults import FaultInjector, faulty
from protocol.loop_channel import Check, LoopChannel
from protocol.messages import ProcessStats, WorldInfo
from protocol.session import SessionOptions, decode_sample, open_session, reliable_publisher, wait_for_world
from protocol.tick_cpu import TickCpu
from protocol.timeouts import SIMULATOR_GONE_GRACE_S

T = TypeVar("T")



class ParticipantExit(Exception):
    """The participant cannot go on; the message says why (shown to the user, exit code 1)."""


class TickBacklog(Generic[T]):
    """The ticks a participant has read and not handled yet, in order. Pure (no Zenoh): tested on its own."""

    def __init__(self) -> None:
        self._ticks: deque[T] = deque()

    def __len__(self) -> int:
        return len(self._ticks)

    def add(self, ticks: Iterable[T]) -> None:
        self._ticks.extend(ticks)

    def next_in_order(self, backlog: int) -> T | None:
        """The next tick, in order; with more than ``backlog`` waiting behind it, the newest (the older ones
        are dropped). None when there is none."""
        if len(self._ticks) > backlog + 1:
            newest = self._ticks[-1]
            self._ticks.clear()
            return newest
        return self._ticks.popleft() if self._ticks else None


class Participant:
    """The session of one participant, with everything the coordinator's and the agents' nodes share.

    ``stat_names`` are the counters its ProcessStats always carries (0 when never counted); the fault
    injector's counters (``QUADTEAM_FAULTS``) are added when it is on. ``exit_error`` is what it raises when
    it cannot go on (the node's own ParticipantExit).
    """

    def __init__(
        self,
        participant_id: str,
        options: SessionOptions,
        log: logging.Logger,
        stat_names: tuple[str, ...],
        exit_error: type[ParticipantExit] = ParticipantExit,
    ) -> None:
        self.participant_id = participant_id
        self._exit_error = exit_error
        self.keys = options.keys
        self.log = log
        self.counters: Counter[str] = Counter()
        self.cpu = TickCpu()
        """the node calls ``cpu.tick(step)`` for each tick it handles"""
        self.simulator_alive = False
        self.simulator_gone = False
        """the simulator's token was seen, then went"""
        self.faults = FaultInjector.from_env()
        self._stat_names = stat_names
        self._declared: list[Any] = []
        self._tokens: list[Any] = []
        self._closing = False
        self.session = open_session(options)
        self._pub_stats = reliable_publisher(self.session, self.keys.stats(participant_id))

    # --- what the node declares -------------------------------------------------------------------------

    def publisher(self, key: str) -> Any:
        """A reliable publisher on ``key``, through the fault injector when it is on."""
        return faulty(reliable_publisher(self.session, key), self.faults)

    def subscribe(self, key: str, callback: Callable[[zenoh.Sample], None]) -> None:
        """Subscribe ``callback`` (it runs on a Zenoh thread) to ``key``; undeclared by ``close``."""
        self._declared.append(self.session.declare_subscriber(key, callback))

    def loop_channel(
        self, key: str, kind: type[M], capacity: int, check: Check[M] | None = None
    ) -> LoopChannel[M]:
        """``key``'s newest ``capacity`` samples, read by the loop (``LoopChannel``); closed by ``close``."""
        channel = LoopChannel(self.session, key, kind, capacity, self.counters, self.log, check)
        self._declared.append(channel.subscriber)
        return channel

    def watch_simulator(self, gone: Callable[[], None]) -> None:
        """Track the simulator's liveliness in ``simulator_alive``; call ``gone`` (on a Zenoh thread) a moment
        after its token goes."""

        def on_token(sample: zenoh.Sample) -> None:
            self.simulator_alive = sample.kind == zenoh.SampleKind.PUT
            if not self.simulator_alive:
                self.simulator_gone = True
                time.sleep(SIMULATOR_GONE_GRACE_S)
                gone()

        key = self.keys.simulator_alive
        self._declared.append(self.session.liveliness().declare_subscriber(key, on_token, history=True))

    def watch_liveliness(self, key: str, callback: Callable[[zenoh.Sample], None]) -> None:
        """Subscribe ``callback`` to the liveliness tokens under ``key``."""
        self._declared.append(self.session.liveliness().declare_subscriber(key, callback))

    def declare_token(self, key: str) -> None:
        """Hold a liveliness token on ``key`` until ``close``."""
        self._tokens.append(self.session.liveliness().declare_token(key))

    def wake(self, channels: Iterable[LoopChannel[Any]]) -> None:
        """End the loop's wait on any of ``channels`` (any thread). A callback that runs while the session
        closes (the loop saw the run end before the callback woke it, and closed) has nothing left to wake."""
        try:
            for channel in channels:
                channel.wake()
        except zenoh.ZError:
            if not self._closing:
                raise

    # --- inputs -----------------------------------------------------------------------------------------

    def decode(self, sample: zenoh.Sample, kind: type[M]) -> M | None:
        """The valid ``kind`` in ``sample``, or None after counting (``rejected_messages``) and logging it."""
        return decode_sample(sample, kind, self.counters, self.log)

    def world_info(self, wait_timeout_s: float, stopped: Callable[[], bool]) -> WorldInfo:
        """The simulator's WorldInfo, waiting up to ``wait_timeout_s``; ``exit_error`` when none comes."""
        info = wait_for_world(self.session, self.keys, wait_timeout_s, stopped)
        if info is None and stopped():
            raise self._exit_error("stopped while waiting for the simulator")
        if info is None:
            raise self._exit_error(
                f"no simulator answered on {self.keys.world_info} within {wait_timeout_s} s"
            )
        return info

    # --- stats and close --------------------------------------------------------------------------------

    def stats(self) -> ProcessStats:
        """Its counters as a ProcessStats: every one of ``stat_names``, its CPU per tick once known
        (``protocol.tick_cpu``), then the fault injector's."""
        values = {name: float(self.counters[name]) for name in self._stat_names}
        self.cpu.add_to(values)
        if self.faults is not None:
            values.update({name: float(v) for name, v in self.faults.counters.items()})
        return ProcessStats(
            participant_id=self.participant_id, step=0, names=tuple(values), values=tuple(values.values())
        )

    def close(self) -> None:
        """Publish the final stats, undeclare everything, close the session (even when a step fails)."""
        self._closing = True
        try:
            self._pub_stats.put(encode(self.stats()))
            for entity in self._declared:
                entity.undeclare()
            for token in self._tokens:
                token.undeclare()
        finally:
            self.session.close()
