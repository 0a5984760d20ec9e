"""What every quadteam process does the same way: logging to stderr with a level flag, and clean stops.

SIGINT and SIGTERM call the process's ``stop`` (it then closes its Zenoh session and exits 0).
"""

from __future__ import annotations

import argparse
import logging
import signal
from collections.abc import Callable
from types import FrameType

LEVELS = ("debug", "info", "warning", "error")


def add_logging_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--log-level", choices=LEVELS, default="info", help="stderr log level (default: info)"
    )


def setup_logging(level: str, name: str) -> None:
    logging.basicConfig(
        level=getattr(logging, level.upper()),
        format=f"%(asctime)s {name} %(levelname)s %(message)s",
        datefmt="%H:%M:%S",
    )


def on_stop_signal(stop: Callable[[], None]) -> None:
    """Call ``stop`` on SIGINT or SIGTERM (a second signal does the same: stopping is idempotent)."""

    def handler(signum: int, _frame: FrameType | None) -> None:
        logging.getLogger("process").info("%s received, stopping", signal.Signals(signum).name)
        stop()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
