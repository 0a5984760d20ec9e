"""Fault injection for tests and drills: a process drops or delays a seeded fraction of what it publishes.

``QUADTEAM_FAULTS`` in a process's environment turns it on, e.g. ``drop=0.05,delay=0.1,delay_s=0.02,seed=3``:
- ``drop``: the fraction of messages never sent;
- ``delay``: the fraction of the others sent ``delay_s`` seconds late, from a timer thread (so they may also
  arrive out of order, as over a congested link);
- ``seed``: the random stream, so a drill can be repeated (the timing it meets still varies).

Only the agent and the coordinator wrap their publishers (commands, statuses, allocations, barrier answers):
the simulator's world stays the ground truth. What was injected is counted and published with the process's
other counters.
"""

from __future__ import annotations

import logging
import os
import random
import threading
from collections import Counter
from dataclasses import dataclass, fields
from typing import Any

from protocol.errors import FieldError

FAULTS_ENV = "QUADTEAM_FAULTS"

log = logging.getLogger("faults")


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """What to inject into a process's publications."""

    drop: float = 0.0
    delay: float = 0.0
    delay_s: float = 0.01
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("drop", "delay"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise FieldError(
                    f"{FAULTS_ENV}.{name}", f"must be a fraction in [0, 1], got {getattr(self, name)}"
                )
        if not 0.0 <= self.delay_s <= 10.0:
            raise FieldError(f"{FAULTS_ENV}.delay_s", f"must be in [0, 10] s, got {self.delay_s}")

    @classmethod
    def parse(cls, text: str) -> FaultSpec:
        """``name=value`` pairs separated by commas; FieldError naming a bad one."""
        types = {f.name: f.type for f in fields(cls)}
        values: dict[str, Any] = {}
        for item in filter(None, (part.strip() for part in text.split(","))):
            name, sep, value = item.partition("=")
            if not sep or name not in types:
                raise FieldError(
                    FAULTS_ENV, f"expected name=value with a name of {sorted(types)}, got {item!r}"
                )
            try:
                values[name] = int(value) if name == "seed" else float(value)
            except ValueError:
                raise FieldError(f"{FAULTS_ENV}.{name}", f"not a number: {value!r}") from None
        return cls(**values)

    @classmethod
    def from_env(cls) -> FaultSpec | None:
        text = os.environ.get(FAULTS_ENV)
        return cls.parse(text) if text else None


class FaultInjector:
    """Decides, message by message, to send, drop or delay; counts what it did. Thread-safe."""

    def __init__(self, spec: FaultSpec) -> None:
        self.spec = spec
        self.counters: Counter[str] = Counter()
        self._random = random.Random(spec.seed)
        self._lock = threading.Lock()
        log.warning("injecting faults into this process's publications: %s", spec)

    @classmethod
    def from_env(cls) -> FaultInjector | None:
        """An injector when ``QUADTEAM_FAULTS`` asks for one, else None."""
        spec = FaultSpec.from_env()
        return cls(spec) if spec is not None else None

    def fate(self) -> str:
        """What happens to the next message: ``sent``, ``dropped`` or ``delayed``."""
        with self._lock:
            draw = self._random.random()
            if draw < self.spec.drop:
                fate = "dropped"
            elif self._random.random() < self.spec.delay:
                fate = "delayed"
            else:
                fate = "sent"
            self.counters[f"injected_{fate}"] += 1
        return fate


class FaultyPublisher:
    """A Zenoh publisher whose ``put`` goes through a FaultInjector."""

    def __init__(self, publisher: Any, injector: FaultInjector) -> None:
        self._publisher = publisher
        self._injector = injector

    def put(self, payload: bytes) -> None:
        fate = self._injector.fate()
        if fate == "sent":
            self._publisher.put(payload)
        elif fate == "delayed":
            timer = threading.Timer(self._injector.spec.delay_s, self._publisher.put, (payload,))
            timer.daemon = True  # a message still in flight when the process ends is lost, as on a wire
            timer.start()

    def undeclare(self) -> None:
        self._publisher.undeclare()


def faulty(publisher: Any, injector: FaultInjector | None) -> Any:
    """``publisher`` through ``injector``, or itself when there is none."""
    return publisher if injector is None else FaultyPublisher(publisher, injector)
