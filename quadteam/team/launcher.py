"""Launching a team: every component its own OS process (subprocess, never fork), stopped cleanly.

The simulator listens on a free loopback port; the agents (and later the coordinator) connect to it; the
launcher itself records the run. Zenoh is opened in the launcher only after every child has been started.
"""

from __future__ import annotations

import logging
import os
import random
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from protocol.process import stop_signals_held

log = logging.getLogger("quadteam")

STOP_GRACE_S = 5.0


PORT_FLOOR = 20000
"""the lowest port :func:`free_tcp_port` picks, above the well-known and most registered services' ports"""


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now, outside the kernel's ephemeral range.

    Every peer listens on ``tcp/127.0.0.1:0``, which the kernel answers from its ephemeral range: a port
    picked there could be handed to one of them before the simulator binds it (seen in CI: the simulator
    failed with "Address already in use" and the observer connected to itself).
    """
    low, _high = _ephemeral_range()
    candidates = list(range(PORT_FLOOR, low)) if low - PORT_FLOOR >= 100 else []
    random.shuffle(candidates)
    for port in candidates[:200]:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
            try:
                sock.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:  # no room below the range: any port
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _ephemeral_range() -> tuple[int, int]:
    try:
        low, high = Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()
        return int(low), int(high)
    except (OSError, ValueError):
        return 32768, 60999  # Linux's default


@dataclass(frozen=True, slots=True)
class ProcessSpec:
    """A component to start: its name (used for its log file) and its ``python -m`` module and arguments."""

    name: str
    module: str
    args: tuple[str, ...]

    @property
    def argv(self) -> list[str]:
        return [sys.executable, "-m", self.module, *self.args]


@dataclass(slots=True)
class Launched:
    spec: ProcessSpec
    popen: subprocess.Popen[bytes]
    log_path: Path

    def tail(self, lines: int = 8) -> str:
        try:
            text = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join(text[-lines:])


@dataclass(slots=True)
class Team:
    """The running processes of one team; ``stop`` ends them all (SIGTERM, then SIGKILL after a grace)."""

    log_dir: Path
    processes: list[Launched] = field(default_factory=list)

    def start(self, spec: ProcessSpec, env: dict[str, str] | None = None) -> Launched:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.log_dir / f"{spec.name}.log"
        with log_path.open("wb") as out:
            # own session: a Ctrl-C on the terminal reaches the launcher, which stops the children in order
            popen = subprocess.Popen(
                spec.argv,
                stdout=out,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env={**os.environ, **(env or {})},
                start_new_session=True,
            )
        launched = Launched(spec, popen, log_path)
        self.processes.append(launched)
        log.debug("started %s (pid %d): %s", spec.name, popen.pid, " ".join(spec.argv))
        return launched

    def failed(self) -> Launched | None:
        """The first process that exited with a non-zero code, if any."""
        return next((p for p in self.processes if p.popen.poll() not in (None, 0)), None)

    def wait(
        self, launched: Launched, timeout_s: float, poll: Callable[[], None] | None = None
    ) -> int | None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            code = launched.popen.poll()
            if code is not None:
                return code
            if poll is not None:
                poll()
            time.sleep(0.05)
        return None

    def stop(self, grace_s: float = STOP_GRACE_S) -> None:
        with stop_signals_held():  # a second Ctrl-C does not leave the rest of the team running
            self._stop(grace_s)

    def _stop(self, grace_s: float) -> None:
        alive = [p for p in self.processes if p.popen.poll() is None]
        for p in alive:
            p.popen.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for p in alive:
            try:
                p.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                log.warning("%s did not stop within %.0f s: killing it", p.spec.name, grace_s)
                p.popen.kill()
                p.popen.wait()
