"""Opening a Zenoh session from command-line flags and the environment.

Local runs need no multicast: the hub process (the simulator, or a router) listens on an explicit loopback
endpoint, every other process connects to it, and peers find each other through Zenoh's gossip over those
links. ``ZENOH_CONFIG`` names a json5 file used as the base; flags given explicitly override it.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from protocol.auth import Credentials
from protocol.codec import M, decode
from protocol.errors import DecodeError, FieldError
from protocol.keys import DEFAULT_NAMESPACE, Keys
from protocol.messages import WorldInfo

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
MODES = ("peer", "client", "router")


@dataclass(frozen=True, slots=True)
class SessionOptions:
    """How a process joins the Zenoh network. Empty ``connect``/``listen`` mean "use the defaults"."""

    mode: str = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    namespace: str = DEFAULT_NAMESPACE
    config_file: str | None = None
    credentials: Credentials | None = None
    """user and password for a router that authenticates (``protocol/auth.py``)"""

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise FieldError("mode", f"must be one of {list(MODES)}, got {self.mode!r}")
        for name in ("connect", "listen"):
            for endpoint in getattr(self, name):
                if "/" not in endpoint:
                    raise FieldError(name, f"endpoint must look like tcp/127.0.0.1:7447, got {endpoint!r}")
        Keys(self.namespace)  # validates the namespace

    @property
    def keys(self) -> Keys:
        return Keys(self.namespace)


def add_session_args(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("zenoh")
    group.add_argument("--mode", choices=MODES, default="peer", help="Zenoh session mode (default: peer)")
    group.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help=f"endpoint to connect to, repeatable (default for non-hub processes: {DEFAULT_ENDPOINT})",
    )
    group.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help=f"endpoint to listen on, repeatable (default for the hub: {DEFAULT_ENDPOINT})",
    )
    group.add_argument(
        "--namespace",
        default=DEFAULT_NAMESPACE,
        help=f"key prefix of this team (default: {DEFAULT_NAMESPACE})",
    )


def options_from_args(args: argparse.Namespace) -> SessionOptions:
    return SessionOptions(
        mode=args.mode,
        connect=tuple(args.connect),
        listen=tuple(args.listen),
        namespace=args.namespace,
        config_file=os.environ.get("ZENOH_CONFIG") or None,
        credentials=Credentials.from_env(),
    )


def build_config(options: SessionOptions, hub: bool = False) -> zenoh.Config:
    """The Zenoh config for ``options``; a ``hub`` listens on the default endpoint when given no endpoints."""
    if options.config_file:
        try:
            config = zenoh.Config.from_file(options.config_file)
        except Exception as exc:  # zenoh raises ZError with the parser's message
            raise FieldError("ZENOH_CONFIG", f"cannot load {options.config_file}: {exc}") from None
    else:
        config = zenoh.Config()
        # explicit endpoints only: multicast scouting is unreliable in containers and CI sandboxes
        config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("mode", json.dumps(options.mode))
    connect, listen = list(options.connect), list(options.listen)
    if not options.config_file and not connect and not listen:
        if hub:
            listen = [DEFAULT_ENDPOINT]
        else:
            connect = [DEFAULT_ENDPOINT]
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(connect))
    if not options.config_file and not listen and options.mode == "peer":
        # peers must be reachable for gossip to mesh them; loopback when talking to a loopback hub
        loopback = all("127.0.0.1" in e or "localhost" in e for e in connect)
        listen = ["tcp/127.0.0.1:0" if loopback else "tcp/0.0.0.0:0"]
    if listen:
        config.insert_json5("listen/endpoints", json.dumps(listen))
    if options.credentials is not None:
        options.credentials.apply(config)
    return config


def open_session(options: SessionOptions, hub: bool = False) -> zenoh.Session:
    """Open a session; the caller must ``close()`` it (zenoh can hang at exit otherwise)."""
    zenoh.init_log_from_env_or("error")
    return zenoh.open(build_config(options, hub=hub))


def reliable_publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """A publisher that never drops (BLOCK), for states, commands and the barrier.

    Batched, not express: an idle link sends a batch at once, so a ping-pong's round trip is the same (0.24
    ms either way, 300 bytes), while three puts in a row cost a third (45 us against 134 us) and reach the
    peer in one write (docs/performance.md).
    """
    return session.declare_publisher(
        key,
        congestion_control=zenoh.CongestionControl.BLOCK,
        express=False,
        priority=zenoh.Priority.REAL_TIME,
    )


def wait_for_world(
    session: zenoh.Session, keys: Keys, timeout_s: float, stopped: Callable[[], bool]
) -> WorldInfo | None:
    """Ask the simulator for its WorldInfo until it answers; None when ``stopped()`` or ``timeout_s`` passes.

    Logs once that it is waiting, naming the key, so a user who started this process first knows why.
    """
    deadline = time.monotonic() + timeout_s
    announced = False
    while not stopped():
        for reply in session.get(keys.world_info, timeout=1.0):
            if reply.ok is not None:
                return decode(reply.ok.payload.to_bytes(), WorldInfo)
        if time.monotonic() > deadline:
            return None
        if not announced:
            logging.getLogger("session").info("waiting for the simulator at %s ...", keys.world_info)
            announced = True
        time.sleep(0.2)
    return None


def decode_sample(
    sample: zenoh.Sample, kind: type[M], counters: Counter[str], logger: logging.Logger
) -> M | None:
    """The validated message in ``sample``, or None after counting and logging why it was refused."""
    try:
        return decode(sample.payload.to_bytes(), kind)
    except DecodeError as exc:
        counters["rejected_messages"] += 1
        logger.warning("rejected message on %s: %s", sample.key_expr, exc)
        return None
