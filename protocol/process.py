"""What every quadteam process does the same way: logging to stderr with a level flag, clean stops, and
command-line numbers checked with a one-line error naming the option.

SIGINT and SIGTERM call the process's ``stop`` (it then closes its Zenoh session and exits 0).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import re
import signal
import threading
from argparse import SUPPRESS
from collections.abc import Callable, Iterator
from types import FrameType
from typing import Any, NoReturn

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


def interrupt_on_stop_signal() -> None:
    """Make SIGINT and SIGTERM raise KeyboardInterrupt: a launcher's ``finally`` then stops its team.

    SIGINT too, explicitly: a process started in the background by a shell script inherits SIGINT ignored,
    and Python then installs no handler of its own.
    """

    def handler(_signum: int, _frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


@contextlib.contextmanager
def stop_signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM ignored while a stop is under way, then their handlers back (in the main thread;
    elsewhere nothing changes: only the main thread may set them).

    A stop that must reach every child, each bounded by its grace and a kill, is then not cut short by a
    second Ctrl-C: raised as KeyboardInterrupt half way, it would leave the children not yet stopped
    running, orphaned, with their teams.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


class HelpFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default, unless it says it already or has none (a flag, or None)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        silent = action.default is None or isinstance(action.default, bool) or action.default == SUPPRESS
        if not action.option_strings or silent or "default" in text:
            return text
        return f"{text} (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line naming the option, whose help gives every default
    (``HelpFormatter``), and that takes a value such as ``-1.3,0,0`` (a comma list starting with a negative
    number) as a value, not as an unknown option."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        if kwargs.get("description"):  # module docstrings serve as help: drop their reStructuredText markup
            kwargs["description"] = plain_text(kwargs["description"])
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        # argparse takes an argument starting with "-" for an option unless it looks like a negative number,
        # and its own test knows only single numbers: widen it to comma lists (``--start -1.3,0,0``)
        self._negative_number_matcher = re.compile(r"^-\d+$|^-\d*\.\d+$|^-[\d.]+(,[-+\d.eE]*)+$")

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def plain_text(text: str) -> str:
    """``text`` without reStructuredText markup: ``code`` and :role:`target` become their plain words."""
    text = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", text)
    return re.sub(r"``([^`]+)``", r"\1", text)


def _parsed(text: str, kind: type[int] | type[float]) -> float:
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected {'an integer' if kind is int else 'a number'}, got {text!r}"
        ) from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def number(
    kind: type[int] | type[float] = float, low: float | None = None, *, above: bool = False
) -> Callable[[str], Any]:
    """An argparse ``type=``: a finite number of ``kind``, >= ``low`` (> ``low`` when ``above``) if given;
    a bad value gives ``argument --opt: expected a number, got 'x'`` or ``... must be > 0, got -1``."""

    def parse(text: str) -> Any:
        value = _parsed(text, kind)
        if low is not None and (value <= low if above else value < low):
            raise argparse.ArgumentTypeError(f"must be {'>' if above else '>='} {low:g}, got {text!r}")
        return value

    parse.__name__ = kind.__name__
    return parse


def number_list(
    item: Callable[[str], Any], count: int | None = None, what: str = "numbers"
) -> Callable[[str], tuple[Any, ...]]:
    """An argparse ``type=``: comma-separated values each read by ``item`` (a ``number``), exactly ``count``
    of them if given; ``what`` names the form in errors, e.g. ``x,y,yaw``."""

    def parse(text: str) -> tuple[Any, ...]:
        parts = text.split(",")
        if count is not None and len(parts) != count:
            raise argparse.ArgumentTypeError(f"expected {what} ({count} numbers), got {text!r}")
        values = []
        for i, part in enumerate(parts):
            try:
                values.append(item(part.strip()))
            except argparse.ArgumentTypeError as exc:
                raise argparse.ArgumentTypeError(f"item {i + 1} of {text!r}: {exc}") from None
        return tuple(values)

    parse.__name__ = "list"
    return parse
