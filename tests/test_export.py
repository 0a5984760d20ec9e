"""The run log reads back whole, and ``quadteam export`` rewrites it as JSON channels with a JSON Schema per
message type (what Foxglove decodes), losing nothing."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from mcap.reader import make_reader

from protocol.codec import decode, encode
from protocol.json_schema import json_schema
from protocol.keys import Keys
from protocol.messages import MESSAGE_TYPES
from protocol.session import SessionOptions, open_session
from quadteam.export import export_json
from quadteam.launcher import free_tcp_port
from quadteam.recorder import Recorder, read_records

from messages_examples import EXAMPLES


def test_every_message_type_has_a_schema_that_names_its_wire_fields() -> None:
    assert {t.KIND for t in MESSAGE_TYPES} == set(EXAMPLES)
    for message in EXAMPLES.values():
        schema = json_schema(type(message))
        wire = message.to_wire()
        assert schema["title"] == message.KIND and set(schema["required"]) == set(wire)
        assert set(schema["properties"]) == set(wire) and schema["additionalProperties"] is False
        assert type(message).from_wire(json.loads(json.dumps(wire))) == message  # JSON loses nothing


def _record_examples(path: Path, copies: int) -> list[tuple[str, bytes]]:
    """Publish every example ``copies`` times through Zenoh into a Recorder writing ``path``."""
    keys = Keys("qt_export")
    session = open_session(
        SessionOptions(listen=(f"tcp/127.0.0.1:{free_tcp_port()}",), namespace=keys.namespace)
    )
    # the tick on its own key, so that readers take the file for a run log
    sent = [
        (keys.tick if kind == "world_tick" else f"{keys.namespace}/log/{kind}", encode(m))
        for _ in range(copies)
        for kind, m in EXAMPLES.items()
    ]
    try:
        recorder = Recorder(session, keys, path)
        for key, payload in sent:
            session.put(key, payload)
        session.put(f"{keys.namespace}/log/garbage", b"\x93\x01")  # recorded, but not a message
        deadline = time.monotonic() + 10.0
        while recorder.count < len(sent) + 1 and time.monotonic() < deadline:
            time.sleep(0.02)
        recorder.close()
    finally:
        session.close()
    return sent


def test_a_recorded_log_reads_back_whole_and_exports_to_json_channels(tmp_path: Path) -> None:
    log, out = tmp_path / "run.mcap", tmp_path / "run.json.mcap"
    sent = _record_examples(log, copies=20)
    records = list(read_records(log))
    assert [(r.key, r.payload) for r in records[:-1]] == sent and records[-1].payload == b"\x93\x01"
    summary = export_json(log, out)
    assert (summary.messages, summary.channels, summary.undecodable) == (len(sent), len(EXAMPLES), 1)
    with out.open("rb") as stream:
        exported = list(make_reader(stream).iter_messages(log_time_order=False))
    assert len(exported) == len(sent)
    for (schema, channel, message), (key, payload), record in zip(exported, sent, records, strict=False):
        original = decode(payload)
        assert channel.topic == key and channel.message_encoding == "json"
        assert schema.encoding == "jsonschema" and json.loads(schema.data)["title"] == original.KIND
        assert type(original).from_wire(json.loads(message.data)) == original
        assert message.log_time == record.log_time_ns


def test_quadteam_export_command_says_what_it_wrote(tmp_path: Path) -> None:
    log = tmp_path / "run.mcap"
    _record_examples(log, copies=1)
    command = [sys.executable, "-m", "quadteam", "export", str(log), str(tmp_path / "out.mcap")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert f"{len(EXAMPLES)} messages on {len(EXAMPLES)} JSON channels (1 undecodable records left out)" in (
        result.stdout
    )
    bad = subprocess.run([*command[:4], str(tmp_path / "missing.mcap"), str(tmp_path / "o.mcap")],
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert bad.returncode == 2 and "missing.mcap: no such file" in bad.stderr
