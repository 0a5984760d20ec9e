"""Finding and waiting for the processes a launcher started, from a test."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def process_table() -> dict[int, tuple[int, str, bytes]]:
    """Every process now: pid -> (parent pid, start time in clock ticks, command line, NUL-separated)."""
    table = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            table[int(entry.name)] = (int(fields[1]), fields[19], (entry / "cmdline").read_bytes())
        except (OSError, IndexError, ValueError):
            continue  # it exited while we looked
    return table


def child_pid(parent: int, argument: str, timeout_s: float = 60.0) -> int:
    """The pid of ``parent``'s child process whose command line holds ``argument``, once it runs."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for pid, (ppid, _, cmdline) in process_table().items():
            if ppid == parent and argument.encode() in cmdline.split(b"\0"):
                return pid
        time.sleep(0.05)
    raise AssertionError(f"no child of {parent} with {argument!r}")


@contextmanager
def reaped(proc: subprocess.Popen[str]) -> Iterator[subprocess.Popen[str]]:
    """``proc`` for the block; killed and waited for if it still runs when the block ends, so that a test
    that fails midway leaves no process behind."""
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def wait_for_text(path: Path, text: str, timeout_s: float = 60.0) -> None:
    """Wait until ``text`` is in the file at ``path``; AssertionError after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not (path.exists() and text in path.read_text(errors="replace")):
        assert time.monotonic() < deadline, f"{text!r} never appeared in {path}"
        time.sleep(0.05)
