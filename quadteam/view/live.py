"""``quadteam view SCENARIO``: watch a running team live in Foxglove (``ws://HOST:8765``).

Joins the team's namespace as an observer, like ``quadteam record`` (``--expect viewer`` on the simulator
makes it wait for the view), and serves the Foxglove WebSocket protocol with foxglove-sdk. The drawing is
:mod:`quadteam.view.scene`'s; this is the loop around it. The Zenoh callbacks only keep the newest payload of
each key (a team sends thousands a second); a frame thread decodes those and publishes about ``--rate``
frames a second of wall time. World events are decoded as they come, so no join, departure or load drop
is missed. Bad payloads are logged once per key, counted and skipped.

Open the Foxglove app, "Open connection", Foxglove WebSocket, ``ws://HOST:8765``; import
``docs/foxglove/layout.json`` for the 3D panel and the plots.

With ``--mujoco``, where a display exists, MuJoCo's own viewer shows the team instead
(:mod:`quadteam.view.mirror`); it is reopened on the recompiled world when a robot joins or leaves.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import foxglove
import zenoh
from foxglove.channels import FrameTransformsChannel, PoseInFrameChannel, SceneUpdateChannel
from foxglove.messages import FrameTransforms, PoseInFrame, SceneUpdate

from protocol.codec import decode
from protocol.errors import DecodeError, FieldError
from protocol.keys import VIEWER_ID, Keys
from protocol.messages import Message
from protocol.process import Parser, add_logging_args, number, on_stop_signal, setup_logging
from protocol.scenario import Scenario, load_scenario
from protocol.session import SessionOptions, add_session_args, open_session, options_from_args
from quadteam.view.scene import JSON_TOPICS, PROTOBUF_TOPICS, STATIC_TOPIC, SceneFrame, TeamScene
from robot_agent.kinds import mjcf_by_kind
from scenarios import resolve

log = logging.getLogger("view")

STATIC_PERIOD_S = 2.0
"""the terrain and the path are sent again this often, for clients that connect later"""
DRAWN_KEYS = ("object/state", "team/allocation", "team/coordinator_log")
"""keys whose newest message is drawn (besides every robot's state and status)"""


@dataclass(frozen=True, slots=True)
class ViewOptions:
    """Where the WebSocket server listens, how often it sends a frame, the observer id."""

    host: str = "127.0.0.1"
    port: int = 8765
    rate_hz: float = 30.0
    observer_id: str = VIEWER_ID

    def __post_init__(self) -> None:
        if not 0 <= self.port <= 65535:
            raise FieldError("--port", f"must be in 0..65535, got {self.port}")
        if not 0 < self.rate_hz <= 1000:
            raise FieldError("--rate", f"must be in (0, 1000] frames/s, got {self.rate_hz}")
        if not self.observer_id or "/" in self.observer_id or "*" in self.observer_id:
            raise FieldError("--id", f"must be one key chunk without '/' or '*', got {self.observer_id!r}")


_CHANNEL_TYPES = {SceneUpdate: SceneUpdateChannel, FrameTransforms: FrameTransformsChannel,
                  PoseInFrame: PoseInFrameChannel}  # fmt: skip


class FoxgloveChannels:
    """The view's channels in one foxglove-sdk context; :meth:`publish` logs one frame to all of them."""

    def __init__(self, context: foxglove.Context) -> None:
        self._channels: dict[str, Any] = {
            topic: _CHANNEL_TYPES[kind](topic, context=context) for topic, kind in PROTOBUF_TOPICS
        }
        for topic, schema in JSON_TOPICS:
            self._channels[topic] = foxglove.Channel(topic, schema=schema, context=context)

    def publish_static(self, static: SceneUpdate) -> None:
        self._channels[STATIC_TOPIC].log(static)

    def publish(self, frame: SceneFrame) -> None:
        for topic, message in frame.messages():
            self._channels[topic].log(message)


class Inbox:
    """The newest payload of every drawn key, filled on Zenoh's threads, emptied by the frame thread into
    ``on_message`` (a scene's or a mirror's)."""

    def __init__(self, keys: Keys, on_message: Callable[[Message], None]) -> None:
        self._on_message = on_message
        self._lock = threading.Lock()
        self._newest: dict[str, bytes] = {}
        self._events: list[bytes] = []
        self._drawn = tuple(f"/{suffix}" for suffix in DRAWN_KEYS)
        self._robot_prefix = keys.namespace + "/robot/"
        self.received = 0
        self.undecodable = 0
        self._reported: set[str] = set()

    def on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if key.endswith("/world/events"):
            with self._lock:
                self._events.append(sample.payload.to_bytes())
        elif key.endswith(self._drawn) or (
            key.startswith(self._robot_prefix) and key.endswith(("/state", "/status"))
        ):
            with self._lock:
                self._newest[key] = sample.payload.to_bytes()
        with self._lock:
            self.received += 1

    def drain(self) -> None:
        """Decode what came since the last call, events first in their order, into the scene."""
        with self._lock:
            events, self._events = self._events, []
            newest, self._newest = self._newest, {}
        for key, payload in [*(("world/events", p) for p in events), *newest.items()]:
            try:
                self._on_message(decode(payload))
            except DecodeError as exc:
                self.undecodable += 1
                if key not in self._reported:  # once per key: a broken publisher would flood the log
                    self._reported.add(key)
                    log.warning("%s: %s (counted, skipped; further ones on this key not logged)", key, exc)


def view(scenario: Scenario, session_options: SessionOptions, options: ViewOptions) -> int:
    """Serve the team's scene until a stop signal; the exit code."""
    stop = threading.Event()
    on_stop_signal(stop.set)
    scene = TeamScene(scenario, mjcf_by_kind())
    context = foxglove.Context()
    channels = FoxgloveChannels(context)
    try:
        server = foxglove.start_server(
            name=f"quadteam {scenario.name}", host=options.host, port=options.port, context=context
        )
    except RuntimeError as exc:  # the port is taken, or the host is not an address of this machine
        log.error("cannot serve on %s:%d: %s", options.host, options.port, exc)
        return 1
    keys = session_options.keys
    session = open_session(session_options)
    inbox = Inbox(keys, scene.on_message)
    frames = 0
    try:
        subscriber = session.declare_subscriber(keys.everything, inbox.on_sample)
        token = session.liveliness().declare_token(keys.observer_alive(options.observer_id))
        log.info(
            "serving %s/** on ws://%s:%d (Foxglove WebSocket)", keys.namespace, options.host, server.port
        )
        period_s = 1.0 / options.rate_hz
        next_static = time.monotonic()
        while not stop.wait(period_s):  # a timed wait, so the main thread runs the signal handlers
            inbox.drain()
            now_ns = time.time_ns()
            if time.monotonic() >= next_static:
                channels.publish_static(scene.static(now_ns))
                next_static = time.monotonic() + STATIC_PERIOD_S
            if scene.sim_time_s is not None:
                channels.publish(scene.frame(now_ns))
                frames += 1
        token.undeclare()
        subscriber.undeclare()
    finally:
        session.close()
        server.stop()
    log.info(
        "%d frames sent; %d messages seen, %d undecodable, %d robot states of an unknown kind",
        frames, inbox.received, inbox.undecodable, scene.unknown_kind,
    )  # fmt: skip
    return 0


def view_in_mujoco(scenario: Scenario, session_options: SessionOptions, options: ViewOptions) -> int:
    """MuJoCo's viewer on a mirror of the team until its window is closed or a stop signal; the exit code."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        log.error("--mujoco needs a display (DISPLAY and WAYLAND_DISPLAY are unset): use the Foxglove view")
        return 2
    import mujoco.viewer

    from quadteam.view.mirror import MujocoMirror

    stop = threading.Event()
    on_stop_signal(stop.set)
    mirror = MujocoMirror(scenario, mjcf_by_kind())
    keys = session_options.keys
    session = open_session(session_options)
    inbox = Inbox(keys, mirror.on_message)
    try:
        subscriber = session.declare_subscriber(keys.everything, inbox.on_sample)
        token = session.liveliness().declare_token(keys.observer_alive(options.observer_id))
        model = mirror.model
        handle = mujoco.viewer.launch_passive(model, mirror.data)
        while not stop.wait(1.0 / options.rate_hz) and handle.is_running():
            inbox.drain()
            if mirror.model is not model:  # a robot joined or left: the world was recompiled
                handle.close()
                model = mirror.model
                handle = mujoco.viewer.launch_passive(model, mirror.data)
            with handle.lock():
                mirror.pose()
            handle.sync()
        handle.close()
        token.undeclare()
        subscriber.undeclare()
    finally:
        session.close()
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="quadteam view", description=__doc__)
    parser.add_argument("scenario", help="the scenario the team runs (file or built-in name): shapes, path")
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on (default: 127.0.0.1)")
    parser.add_argument(
        "--port", type=number(int, 0), default=8765, help="TCP port, 0 for any free one (default: 8765)"
    )
    parser.add_argument(
        "--rate", type=number(float, 0, above=True), default=30.0, help="frames a second (default: 30)"
    )
    parser.add_argument("--id", default=VIEWER_ID, help="observer id, as in the simulator's --expect")
    parser.add_argument(
        "--mujoco", action="store_true", help="open MuJoCo's own viewer instead (needs a display)"
    )
    add_session_args(parser)
    add_logging_args(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    setup_logging(args.log_level, "view")
    try:
        scenario = load_scenario(resolve(args.scenario))
        options = ViewOptions(host=args.host, port=args.port, rate_hz=args.rate, observer_id=args.id)
        session_options = options_from_args(args)
    except FieldError as exc:
        log.error("%s", exc)
        return 2
    return (view_in_mujoco if args.mujoco else view)(scenario, session_options, options)


if __name__ == "__main__":
    sys.exit(main())
