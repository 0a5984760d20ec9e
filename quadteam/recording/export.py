"""``quadteam export LOG OUT``: a run's log rewritten as a file Foxglove opens as it is.

The recorder keeps each payload exactly as it crossed the wire (msgpack, which Foxglove does not decode).
The export writes:

- one channel per Zenoh key with message encoding ``json`` and the message type's JSON Schema (schema
  encoding ``jsonschema``, ``protocol/json_schema.py``), so every field shows by name. ``RobotState``'s
  ``base_quat`` stays as the protocol has it, w first; the scene channels below put w last, as Foxglove does;
- given the run's scenario (``scenario.toml`` beside the log, or ``scenario=``), the scene that
  ``quadteam view`` draws live (:mod:`quadteam.view.scene`: ``/scene``, ``/scene/static``, ``/tf``,
  ``/object/pose`` with Foxglove's own protobuf schemas, and the ``/plots/*`` JSON topics), at
  ``SCENE_RATE_HZ`` of simulated time.

``log_time`` is simulated time (the message's ``sim_time_s``, or for messages without one the newest seen
before it), so a run plays back at the speed it was simulated, not at its real-time factor. A record that
does not decode is left out and counted.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.writer import Writer

from protocol.errors import DecodeError
from protocol.json_schema import json_schema
from protocol.scenario import Scenario
from quadteam.recording.recorder import read_records

SCENE_RATE_HZ = 30.0


@dataclass(frozen=True, slots=True)
class ExportSummary:
    """What an export wrote: messages on JSON channels, those channels, records left out, scene frames and
    the scene's messages (``messages + scene_messages`` is the file's message count)."""

    messages: int
    channels: int
    undecodable: int
    scene_frames: int = 0
    scene_messages: int = 0


class _SceneWriter:
    """The scene's messages into an MCAP ``Writer``: Foxglove's protobuf schemas and the plots' JSON."""

    def __init__(self, writer: Writer, scenario: Scenario) -> None:
        # foxglove-sdk is the optional 'view' extra: imported only when a scene is asked for
        from quadteam.view.scene import JSON_TOPICS, PROTOBUF_TOPICS, STATIC_TOPIC, TeamScene
        from robot_agent.kinds import mjcf_by_kind

        self._writer = writer
        self._static_topic = STATIC_TOPIC
        self.scene = TeamScene(scenario, mjcf_by_kind())
        self._channels: dict[str, int] = {}
        schemas: dict[str, int] = {}  # one schema record per message type, however many topics carry it
        for topic, kind in PROTOBUF_TOPICS:
            schema = kind.get_schema()
            if schema.name not in schemas:
                schemas[schema.name] = writer.register_schema(
                    name=schema.name, encoding=schema.encoding, data=schema.data
                )
            self._channels[topic] = writer.register_channel(topic, "protobuf", schemas[schema.name])
        for topic, json_schema_ in JSON_TOPICS:
            schema_id = writer.register_schema(
                name=json_schema_["title"], encoding="jsonschema", data=json.dumps(json_schema_).encode()
            )
            self._channels[topic] = writer.register_channel(topic, "json", schema_id)
        self.frames = 0
        self.messages = 0
        self._next_frame_s = 0.0
        self._static_written = False

    def after(self, message: Any) -> None:
        """Feed ``message``; write a frame when ``1 / SCENE_RATE_HZ`` of simulated time has passed."""
        self.scene.on_message(message)
        sim_time_s = self.scene.sim_time_s
        if sim_time_s is None or sim_time_s < self._next_frame_s:
            return
        stamp_ns = round(sim_time_s * 1e9)
        if not self._static_written:
            self._add(self._static_topic, self.scene.static(stamp_ns).encode(), stamp_ns)
            self._static_written = True
        for topic, message in self.scene.frame(stamp_ns).messages():
            plot = isinstance(message, dict)
            self._add(
                topic, json.dumps(message, allow_nan=False).encode() if plot else message.encode(), stamp_ns
            )
        self.frames += 1
        # on a fixed grid of simulated time, so frames do not drift by a tick each
        self._next_frame_s = (math.floor(sim_time_s * SCENE_RATE_HZ + 1e-6) + 1) / SCENE_RATE_HZ - 1e-9

    def _add(self, topic: str, data: bytes, stamp_ns: int) -> None:
        self._writer.add_message(self._channels[topic], log_time=stamp_ns, data=data, publish_time=stamp_ns)
        self.messages += 1


def export_log(log: Path, out: Path, scenario: Scenario | None = None) -> ExportSummary:
    """Write ``log`` (a recorder's MCAP) to ``out`` for Foxglove: JSON channels, and the scene if given a
    ``scenario``.

    Raises LogError when ``log`` is not a run log, before ``out`` is touched.
    """
    if log.resolve() == out.resolve():
        raise ValueError(f"export would overwrite its input {log}")
    records = read_records(log)
    schemas: dict[str, int] = {}
    channels: dict[tuple[str, str], int] = {}
    messages = undecodable = 0
    newest_ns = 0  # simulated time of the newest message with one, ns
    with out.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="quadteam export")
        scene = _SceneWriter(writer, scenario) if scenario is not None else None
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
            sim_time_s = getattr(message, "sim_time_s", None)
            stamp_ns = newest_ns if sim_time_s is None else round(sim_time_s * 1e9)
            newest_ns = max(newest_ns, stamp_ns)
            data = json.dumps(message.to_wire(), allow_nan=False).encode()
            writer.add_message(
                channel, log_time=stamp_ns, publish_time=stamp_ns, data=data, sequence=messages
            )
            messages += 1
            if scene is not None:
                scene.after(message)
        writer.finish()
    if scene is None:
        return ExportSummary(messages, len(channels), undecodable)
    return ExportSummary(messages, len(channels), undecodable, scene.frames, scene.messages)
