"""``quadteam export LOG OUT``: a run's log rewritten for Foxglove, which decodes JSON but not msgpack.

The recorder keeps each payload exactly as it crossed the wire (msgpack). The export writes one channel per
Zenoh key with message encoding ``json``, and beside it the message type's JSON Schema (schema encoding
``jsonschema``, ``protocol/json_schema.py``), so every field shows by name. Times are kept: ``log_time`` is
when the recorder received the message. A record that does not decode is left out and counted.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from mcap.writer import Writer

from protocol.errors import DecodeError
from protocol.json_schema import json_schema
from quadteam.recorder import read_records


@dataclass(frozen=True, slots=True)
class ExportSummary:
    """What an export wrote."""

    messages: int
    channels: int
    undecodable: int


def export_json(log: Path, out: Path) -> ExportSummary:
    """Write ``log`` (a recorder's MCAP) to ``out`` as JSON channels with a JSON Schema per message type.

    Raises LogError when ``log`` is not a run log, before ``out`` is touched.
    """
    if log.resolve() == out.resolve():
        raise ValueError(f"export would overwrite its input {log}")
    records = read_records(log)
    schemas: dict[str, int] = {}
    channels: dict[tuple[str, str], int] = {}
    messages = undecodable = 0
    with out.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="quadteam export")
        for record in records:
            try:
                message = record.message()
            except DecodeError:
                undecodable += 1
                continue
            kind = message.KIND
            if kind not in schemas:
                schema = json.dumps(json_schema(type(message))).encode()
                schemas[kind] = writer.register_schema(name=kind, encoding="jsonschema", data=schema)
            channel = channels.get((record.key, kind))
            if channel is None:
                channel = writer.register_channel(
                    topic=record.key, message_encoding="json", schema_id=schemas[kind]
                )
                channels[(record.key, kind)] = channel
            data = json.dumps(message.to_wire(), allow_nan=False).encode()
            writer.add_message(
                channel, log_time=record.log_time_ns, publish_time=record.log_time_ns, data=data,
                sequence=messages,
            )  # fmt: skip
            messages += 1
        writer.finish()
    return ExportSummary(messages, len(channels), undecodable)
