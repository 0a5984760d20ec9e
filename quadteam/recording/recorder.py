"""Recording everything a team says on its namespace into an MCAP file, written incrementally.

Each Zenoh key becomes an MCAP channel (message encoding ``msgpack``, the payload exactly as it crossed the
wire); records are written unchunked and the file is flushed twice a second, so a run that is killed keeps
everything up to the kill.

The samples wait in Zenoh's own queue, in the order they came, and a thread writes what has come every
``DRAIN_PERIOD_S``: one wake-up per period rather than one per message, for a team that puts thousands of
messages a second (a callback per sample woke a Python thread for each).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import zenoh
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import NonSeekingReader
from mcap.writer import Writer

from protocol.codec import decode
from protocol.errors import DecodeError, FieldError
from protocol.keys import Keys
from protocol.messages import Message

FLUSH_PERIOD_S = 0.5
DRAIN_PERIOD_S = 0.02
"""how often the recorder writes what has come: a record's log time is when it was written, at most this
after it came"""
QUEUE_CAPACITY = 1 << 18
"""samples Zenoh holds for the recorder between two drains: minutes of a large team's traffic, so a slow
write never blocks the session's receiving"""
MCAP_MAGIC = b"\x89MCAP0\r\n"
TEAM_CHANNELS = ("world/tick", "object/state", "world/events")
"""keys (after the namespace) of which a run log holds at least one: the simulator publishes them all"""


class LogError(FieldError):
    """A file is not a run log that can be read; ``field`` is its path, ``problem`` says what is wrong."""


@dataclass(frozen=True, slots=True)
class Record:
    """One recorded message: the key it came on, its wall-clock receive time and its raw payload."""

    key: str
    log_time_ns: int
    payload: bytes

    def message(self) -> Message:
        return decode(self.payload)


class Recorder:
    """Subscribes to ``keys.everything`` and appends every sample to ``path``.

    ``on_message`` (optional) sees each decoded message on the recorder's thread, in order: keep it short.
    ``watched`` (key suffixes, e.g. ``("world/events",)``) limits it to those keys; None: every key.
    Everything else is written as it came, undecoded: decoding a team's whole traffic took a quarter of a
    core.
    """

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        path: Path,
        on_message: Callable[[str, Message], None] | None = None,
        watched: tuple[str, ...] | None = None,
    ) -> None:
        self._file: BinaryIO = path.open("wb")
        self._writer = Writer(self._file, use_chunking=False)
        self._writer.start(profile="", library="quadteam")
        self._channels: dict[str, int] = {}
        self._lock = threading.Lock()
        self._last_flush = time.monotonic()
        self._on_message = on_message
        self._watched = None if watched is None else tuple(f"/{suffix}" for suffix in watched)
        self.count = 0
        self.undecodable = 0
        self._closed = False
        self._stop = threading.Event()
        self._subscriber = session.declare_subscriber(
            keys.everything, zenoh.handlers.FifoChannel(QUEUE_CAPACITY)
        )
        self._thread = threading.Thread(target=self._run, name="recorder", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(DRAIN_PERIOD_S):
            self._drain()

    def _drain(self) -> None:
        """Write every sample that has come, in order; then hand the watched ones to ``on_message``."""
        watched: list[tuple[str, bytes]] = []
        with self._lock:
            if self._closed:
                return
            now = time.time_ns()
            while (sample := self._subscriber.try_recv()) is not None:
                key = str(sample.key_expr)
                payload = sample.payload.to_bytes()
                channel = self._channels.get(key)
                if channel is None:
                    channel = self._writer.register_channel(key, message_encoding="msgpack", schema_id=0)
                    self._channels[key] = channel
                self._writer.add_message(
                    channel, log_time=now, data=payload, publish_time=now, sequence=self.count
                )
                self.count += 1
                if self._on_message is not None and (self._watched is None or key.endswith(self._watched)):
                    watched.append((key, payload))
            if time.monotonic() - self._last_flush > FLUSH_PERIOD_S:
                self._file.flush()
                self._last_flush = time.monotonic()
        for key, payload in watched:
            try:
                message = decode(payload)
            except DecodeError:
                self.undecodable += 1
                continue
            self._on_message(key, message)  # type: ignore[misc]

    def close(self) -> None:
        """Write what has come, then stop and close the file."""
        self._stop.set()
        self._thread.join()
        self._drain()
        self._subscriber.undeclare()
        with self._lock:
            self._closed = True
            self._writer.finish()
            self._file.close()


def check_run_log(path: Path) -> None:
    """Raise LogError, one line naming the file and what is wrong, unless ``path`` is a run log: an MCAP file
    with at least one record on one of the team's channels (``TEAM_CHANNELS``, in any namespace).

    Every reader of a log goes through here (``read_records``), so that a wrong file gives that line and not
    a traceback or a report of nothing. It stops at the first team record, so it costs little on a real log.
    """
    if not path.exists():
        raise LogError(str(path), "no such file")
    if not path.is_file():
        raise LogError(str(path), "not a file")
    try:
        with path.open("rb") as stream:
            head = stream.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise LogError(str(path), f"cannot read it: {exc.strerror}") from None
    if not head:
        raise LogError(str(path), "empty file, not a run log")
    if head != MCAP_MAGIC:
        raise LogError(str(path), "not an MCAP file (it does not start with MCAP's magic bytes)")
    for record in _stream(path):
        if record.key.endswith(tuple(f"/{c}" for c in TEAM_CHANNELS)):
            return
    raise LogError(
        str(path), f"an MCAP file with none of a run's channels ({', '.join(TEAM_CHANNELS)}): not a run log"
    )


def read_records(path: Path) -> Iterator[Record]:
    """Every record of a log written by :class:`Recorder`, in the order they were written.

    Raises LogError at once if ``path`` is not a run log (``check_run_log``). Read as a stream, front to
    back: a log cut short by a kill has no summary at its end (which a seeking reader looks for first) and
    may end in a partial record; it reads up to its last whole record.
    """
    check_run_log(path)
    return _stream(path)


def decoded(records: Iterable[Record]) -> Iterator[Message]:
    """The messages of ``records`` in order; undecodable ones are skipped (the log keeps them raw)."""
    for record in records:
        try:
            yield record.message()
        except DecodeError:
            continue


def _stream(path: Path) -> Iterator[Record]:
    with path.open("rb") as stream:
        messages = NonSeekingReader(stream).iter_messages(log_time_order=False)
        count = 0
        while True:
            try:
                _schema, channel, message = next(messages)
            except (StopIteration, EndOfFile):
                return
            except McapError as exc:  # not a cut: a record that is there but broken
                raise LogError(str(path), f"broken after {count} records: {exc}") from None
            count += 1
            yield Record(channel.topic, message.log_time, message.data)
