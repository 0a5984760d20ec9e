"""Finding and waiting for the processes a launcher started, from a test."""

from __future__ import annotations

import time
from pathlib import Path


def child_pid(parent: int, argument: str, timeout_s: float = 60.0) -> int:
    """The pid of ``parent``'s child process whose command line holds ``argument``, once it runs."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
                argv = (entry / "cmdline").read_bytes().split(b"\0")
            except (OSError, IndexError, ValueError):
                continue  # it exited while we looked
            if ppid == parent and argument.encode() in argv:
                return int(entry.name)
        time.sleep(0.05)
    raise AssertionError(f"no child of {parent} with {argument!r}")


def wait_for_text(path: Path, text: str, timeout_s: float = 60.0) -> None:
    """Wait until ``text`` is in the file at ``path``; AssertionError after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not (path.exists() and text in path.read_text(errors="replace")):
        assert time.monotonic() < deadline, f"{text!r} never appeared in {path}"
        time.sleep(0.05)
