"""``python -m robot_agent --id r1``: one robot's agent; it spawns its robot and controls it."""

from __future__ import annotations

import argparse
import logging
import sys

from protocol.errors import FieldError
from protocol.process import add_logging_args, on_stop_signal, setup_logging
from protocol.session import add_session_args, options_from_args
from robot_agent.kinds import KINDS
from robot_agent.node import AgentConfig, AgentExit, AgentNode


def _pose(text: str) -> tuple[float, float, float]:
    parts = [float(v) for v in text.split(",")]
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected x,y,yaw, got {text!r}")
    return (parts[0], parts[1], parts[2])


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="quadteam agent", description=__doc__)
    parser.add_argument("--id", required=True, help="robot id, [a-z][a-z0-9_]*, unique in the team")
    parser.add_argument(
        "--robot", default="pusher", choices=sorted(KINDS), help="robot kind (default: pusher)"
    )
    parser.add_argument("--face", default="-x", choices=("-x", "+x", "-y", "+y"), help="assigned face")
    parser.add_argument("--offset", type=float, default=0.0, help="assigned offset along the face, m")
    parser.add_argument("--start", type=_pose, default=(0.0, 0.0, 0.0), help="start pose x,y,yaw (m, m, rad)")
    parser.add_argument("--join-at", type=float, default=0.0, help="simulated time to join the world at, s")
    parser.add_argument(
        "--leave-at", type=float, help="simulated time to leave the team at, s (default: never)"
    )
    parser.add_argument(
        "--wait-timeout",
        type=float,
        default=60.0,
        help="seconds to wait for the simulator before giving up (default: 60)",
    )
    add_session_args(parser)
    add_logging_args(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    setup_logging(args.log_level, f"agent[{args.id}]")
    log = logging.getLogger("robot_agent")
    try:
        config = AgentConfig(
            robot_id=args.id,
            kind=args.robot,
            face=args.face,
            offset_m=args.offset,
            start=args.start,
            join_at_s=args.join_at,
            leave_at_s=args.leave_at,
            wait_timeout_s=args.wait_timeout,
        )
        options = options_from_args(args)
    except FieldError as exc:
        log.error("%s", exc)
        return 2
    node = AgentNode(config, options)
    on_stop_signal(node.stop)
    try:
        node.run()
    except AgentExit as exc:
        log.error("%s", exc)
        return 1
    finally:
        node.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
