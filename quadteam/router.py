"""``quadteam router``: a Zenoh router, for teams whose processes sit on several hosts or in containers.

It is a Zenoh session in router mode: every other process connects to it (``--connect tcp/HOST:7447``) and
it routes their traffic, so no process needs multicast or to know the others' addresses. It serves every
namespace. Peers on one machine work without it (the simulator is their hub). It logs each node that
connects or leaves, and exits 0 on SIGINT or SIGTERM after closing its session.

With ``--credentials FILE`` (``user:password`` lines) it refuses clients without valid credentials, and
its access control lets only ``--member`` users publish, only under ``--namespace``; an ``--agent
USER=ROBOT`` user may publish only as that robot's agent (``protocol/auth.py``).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import zenoh

from protocol.auth import RouterSecurity
from protocol.errors import FieldError
from protocol.keys import DEFAULT_NAMESPACE
from protocol.process import Parser, add_logging_args, on_stop_signal, setup_logging

DEFAULT_LISTEN = "tcp/0.0.0.0:7447"

log = logging.getLogger("router")


@dataclass(frozen=True, slots=True)
class RouterOptions:
    """Where the router listens, which other routers it links to, and an optional base config file."""

    listen: tuple[str, ...] = (DEFAULT_LISTEN,)
    connect: tuple[str, ...] = ()
    config_file: str | None = None
    security: RouterSecurity | None = None

    def __post_init__(self) -> None:
        if not self.listen:
            raise FieldError("listen", "a router needs at least one endpoint to listen on")
        for name in ("listen", "connect"):
            for endpoint in getattr(self, name):
                if "/" not in endpoint:
                    raise FieldError(name, f"endpoint must look like tcp/0.0.0.0:7447, got {endpoint!r}")

    def config(self) -> zenoh.Config:
        if self.config_file:
            try:
                config = zenoh.Config.from_file(self.config_file)
            except Exception as exc:  # zenoh raises ZError with the parser's message
                raise FieldError("ZENOH_CONFIG", f"cannot load {self.config_file}: {exc}") from None
        else:
            config = zenoh.Config()
            # the router is the rendezvous: nobody needs to find it by multicast
            config.insert_json5("scouting/multicast/enabled", "false")
        config.insert_json5("mode", json.dumps("router"))
        config.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        if self.connect:
            config.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        if self.security is not None:
            self.security.apply(config)
        return config


def _on_transport(event: zenoh.TransportEvent) -> None:
    transport = event.transport
    verb = "connected" if event.kind == zenoh.SampleKind.PUT else "disconnected"
    log.info("%s %s %s", str(transport.whatami).lower().split(".")[-1], transport.zid, verb)


def serve(options: RouterOptions) -> None:
    """Run the router until SIGINT or SIGTERM."""
    zenoh.init_log_from_env_or("error")
    stop = threading.Event()
    on_stop_signal(stop.set)
    session = zenoh.open(options.config())
    try:
        listener = session.info.declare_transport_events_listener(_on_transport)
        log.info("router %s listening on %s", session.info.zid(), ", ".join(options.listen))
        if (security := options.security) is not None:
            log.info(
                "authentication on (%s); members %s may publish under %s/**, nobody else",
                security.dictionary_file,
                ", ".join(security.members),
                security.namespace,
            )
            for user, robot_id in security.agents:
                log.info("%s may publish only as %s's agent", user, robot_id)
        # a timed wait, so the main thread runs the signal handlers promptly
        while not stop.wait(0.5):
            pass
        listener.undeclare()
    finally:
        session.close()
    log.info("router closed")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="quadteam router", description=__doc__)
    parser.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help=f"endpoint to listen on, repeatable (default: {DEFAULT_LISTEN})",
    )
    parser.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="another router to link to, repeatable (default: none)",
    )
    parser.add_argument(
        "--credentials",
        metavar="FILE",
        help="authenticate clients against FILE (user:password lines) and turn access control on",
    )
    parser.add_argument(
        "--member",
        action="append",
        default=[],
        metavar="USER",
        help="with --credentials: a user who may publish (repeatable; the other users may only subscribe)",
    )
    parser.add_argument(
        "--agent",
        action="append",
        default=[],
        metavar="USER=ROBOT",
        help="with --credentials: a user who may publish only as ROBOT's agent (repeatable)",
    )
    parser.add_argument(
        "--namespace",
        default=DEFAULT_NAMESPACE,
        help=f"with --credentials: the only key prefix members may use (default: {DEFAULT_NAMESPACE})",
    )
    add_logging_args(parser)
    return parser


def _agent(text: str) -> tuple[str, str]:
    user, sep, robot_id = text.partition("=")
    if not sep or not user or not robot_id:
        raise FieldError("--agent", f"expected USER=ROBOT, got {text!r}")
    return user, robot_id


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    setup_logging(args.log_level, "router")
    try:
        for flag in ("member", "agent"):
            if getattr(args, flag) and not args.credentials:
                raise FieldError(f"--{flag}", "needs --credentials: without authentication nobody has a name")
        security = None
        if args.credentials:
            agents = tuple(_agent(text) for text in args.agent)
            security = RouterSecurity(Path(args.credentials), tuple(args.member), args.namespace, agents)
        options = RouterOptions(
            listen=tuple(args.listen) or (DEFAULT_LISTEN,),
            connect=tuple(args.connect),
            config_file=os.environ.get("ZENOH_CONFIG") or None,
            security=security,
        )
        serve(options)
    except FieldError as exc:
        log.error("%s", exc)
        return 2
    except zenoh.ZError as exc:
        log.error("cannot start the router on %s: %s", ", ".join(args.listen or [DEFAULT_LISTEN]), exc)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
