"""Recording everything a team says on its namespace into an MCAP file, written incrementally.

Each Zenoh key becomes an MCAP channel (message encoding ``msgpack``, the payload exactly as it crossed the
wire); records are written unchunked and the file is flushed twice a second, so a run that is killed keeps
everything up to the kill.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import zenoh
from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader
from mcap.writer import Writer

from protocol.codec import decode
from protocol.errors import DecodeError
from protocol.keys import Keys
from protocol.messages import Message

FLUSH_PERIOD_S = 0.5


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

    ``on_message`` (optional) sees each decoded message on the Zenoh thread: keep it short.
    """

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        path: Path,
        on_message: Callable[[str, Message], None] | None = None,
    ) -> None:
        self._file: BinaryIO = path.open("wb")
        self._writer = Writer(self._file, use_chunking=False)
        self._writer.start(profile="", library="quadteam")
        self._channels: dict[str, int] = {}
        self._lock = threading.Lock()
        self._last_flush = time.monotonic()
        self._on_message = on_message
        self.count = 0
        self.undecodable = 0
        self._closed = False
        self._subscriber = session.declare_subscriber(keys.everything, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        now = time.time_ns()
        with self._lock:
            if self._closed:
                return
            channel = self._channels.get(key)
            if channel is None:
                channel = self._writer.register_channel(topic=key, message_encoding="msgpack", schema_id=0)
                self._channels[key] = channel
            self._writer.add_message(
                channel, log_time=now, data=payload, publish_time=now, sequence=self.count
            )
            self.count += 1
            if time.monotonic() - self._last_flush > FLUSH_PERIOD_S:
                self._file.flush()
                self._last_flush = time.monotonic()
        if self._on_message is not None:
            try:
                message = decode(payload)
            except DecodeError:
                self.undecodable += 1
                return
            self._on_message(key, message)

    def close(self) -> None:
        self._subscriber.undeclare()
        with self._lock:
            self._closed = True
            self._writer.finish()
            self._file.close()


def read_records(path: Path) -> Iterator[Record]:
    """Every record of a log written by :class:`Recorder`, in the order they were written.

    Read as a stream, front to back: a log cut short by a kill has no summary at its end (which a seeking
    reader looks for first) and may end in a partial record; it reads up to its last whole record.
    """
    with path.open("rb") as stream:
        messages = NonSeekingReader(stream).iter_messages(log_time_order=False)
        while True:
            try:
                _schema, channel, message = next(messages)
            except (StopIteration, EndOfFile):
                return
            yield Record(channel.topic, message.log_time, message.data)
