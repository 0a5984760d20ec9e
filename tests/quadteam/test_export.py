"""The run log reads back whole, and ``quadteam export`` rewrites it as JSON channels with a JSON Schema per
message type (what Foxglove decodes), losing nothing."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from protocol.codec import decode, encode
from protocol.json_schema import json_schema
from protocol.keys import Keys
from protocol.messages import MESSAGE_TYPES, ObjectState
from protocol.session import SessionOptions, open_session
from quadteam.recording.export import ExportSummary, export_log
from quadteam.recording.recorder import Recorder, read_records
from quadteam.team.launcher import free_tcp_port

from helpers.foxglove_decode import as_dict, decoder
from helpers.messages_examples import EXAMPLES
from helpers.worlds import scenario, write_log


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
    summary = export_log(log, out)
    assert (summary.messages, summary.channels, summary.undecodable) == (len(sent), len(EXAMPLES), 1)
    with out.open("rb") as stream:
        exported = list(make_reader(stream).iter_messages(log_time_order=False))
    assert len(exported) == len(sent)
    newest_ns = 0
    for (schema, channel, message), (key, payload) in zip(exported, sent, strict=False):
        original = decode(payload)
        assert channel.topic == key and channel.message_encoding == "json"
        assert schema.encoding == "jsonschema" and json.loads(schema.data)["title"] == original.KIND
        assert type(original).from_wire(json.loads(message.data)) == original
        # simulated time: the message's own, or for one without, the newest before it
        sim_time_s = getattr(original, "sim_time_s", None)
        expected_ns = newest_ns if sim_time_s is None else round(sim_time_s * 1e9)
        newest_ns = max(newest_ns, expected_ns)
        assert message.log_time == expected_ns


def _export_moving_object(tmp_path: Path, steps: int) -> tuple[Path, ExportSummary]:
    """Export a log of ``steps`` object states 2 ms apart (moving along x) with its scenario's scene."""
    log, out = tmp_path / "run.mcap", tmp_path / "foxglove.mcap"
    states = [
        ObjectState(step=i, sim_time_s=0.002 * i, pose=(0.001 * i, 0.0, 0.0), velocity=(0.5, 0.0, 0.0))
        for i in range(steps)
    ]
    write_log(log, [("qt/object/state", encode(s)) for s in states])
    return out, export_log(log, out, scenario())


def _scene_update() -> type:
    """foxglove-sdk's SceneUpdate: the scene channels need the 'view' extra (the test skips without it)."""
    return pytest.importorskip("foxglove.messages", reason="the scene needs the 'view' extra").SceneUpdate


def test_an_export_with_its_scenario_has_foxglove_scene_channels_in_simulated_time(tmp_path: Path) -> None:
    scene_update = _scene_update()
    out, summary = _export_moving_object(tmp_path, 500)
    assert summary.scene_frames == 30  # 1 s of simulated time at 30 Hz
    with out.open("rb") as stream:
        messages = list(make_reader(stream).iter_messages(topics=["/scene"]))
    assert len(messages) == 30
    shipped = scene_update.get_schema()
    scene_class = decoder(shipped.name, shipped.data)
    shipped_as = (shipped.name, "protobuf", "protobuf")
    xs = []
    for schema, channel, message in messages:
        assert (schema.name, schema.encoding, channel.message_encoding) == shipped_as
        assert schema.data == shipped.data  # the schema foxglove-sdk ships, byte for byte
        (obj,) = (e for e in as_dict(scene_class, message.data)["entities"] if e["id"] == "object")
        xs.append(obj["cubes"][0]["pose"]["position"]["x"])
    # a frame at the first state at or after each 1/30 s of simulated time, stamped with its time
    steps = [math.ceil(k / 30 / 0.002 - 1e-6) for k in range(30)]
    assert [m.log_time for _, _, m in messages] == [2_000_000 * step for step in steps]
    assert xs == pytest.approx([0.001 * step for step in steps])


@pytest.mark.system
def test_quadteam_export_command_says_what_it_wrote(tmp_path: Path) -> None:
    log = tmp_path / "run.mcap"
    _record_examples(log, copies=1)
    command = [sys.executable, "-m", "quadteam", "export", str(log), str(tmp_path / "out.mcap")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    n = len(EXAMPLES)
    assert f"{n} messages: {n} on {n} JSON channels (1 undecodable records left out)" in result.stdout
    bad = subprocess.run([*command[:4], str(tmp_path / "missing.mcap"), str(tmp_path / "o.mcap")],
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert bad.returncode == 2 and "missing.mcap: no such file" in bad.stderr


def test_an_export_registers_each_schema_once_and_counts_every_message_it_wrote(tmp_path: Path) -> None:
    _scene_update()
    out, summary = _export_moving_object(tmp_path, 100)
    with out.open("rb") as stream:
        file = make_reader(stream).get_summary()
    names = [schema.name for schema in file.schemas.values()]
    assert len(names) == len(set(names))  # SceneUpdate serves /scene and /scene/static
    assert file.statistics.message_count == summary.messages + summary.scene_messages
