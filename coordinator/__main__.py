"""``quadteam coordinator SCENARIO``: levels 1 and 2, the object controller and the force allocation.

It reads only the scenario's task (name, duration, seed, desired trajectory or goal, obstacles), never the
object's truth. A goal's way is planned at the start and again when the object strays (``coordinator.goal``).
"""

from __future__ import annotations

import argparse
import logging
import sys

from coordinator.adaptive import AdaptiveGains
from coordinator.faces import FaceRules
from coordinator.goal import GoalRules
from coordinator.node import CoordinatorConfig, CoordinatorExit, CoordinatorNode
from coordinator.planner import ALLOCATORS, CONTROLLERS, PlannerConfig
from coordinator.steering import SteeringRules
from protocol.errors import FieldError
from protocol.process import Parser, add_logging_args, number, on_stop_signal, setup_logging
from protocol.scenario import load_task
from protocol.session import add_session_args, options_from_args
from scenarios import resolve


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="quadteam coordinator", description=__doc__)
    parser.add_argument("scenario", help="a scenario file, or the name of a built-in scenario")
    parser.add_argument(
        "--controller",
        choices=CONTROLLERS,
        default="adaptive",
        help="level 1: adaptive (the paper) or pd (the baseline, -K_D s only)",
    )
    parser.add_argument(
        "--allocator",
        choices=ALLOCATORS,
        default="qp",
        help="level 2: qp (eq. 20) or heuristic (contact offsets from the yaw error, eq. 28)",
    )
    parser.add_argument(
        "--face-changes",
        choices=("on", "off"),
        default="on",
        help="whether robots may be sent to another face when theirs cannot give the push "
        "(coordinator/faces.py; default: on)",
    )
    parser.add_argument(
        "--steering",
        choices=("on", "off"),
        default="on",
        help="whether the object may be turned toward its path where no face change can give the push "
        "across (coordinator/steering.py; default: on)",
    )
    parser.add_argument(
        "--heuristic-gain",
        type=number(float, 0),
        default=PlannerConfig().heuristic_gain_m_per_rad,
        help="k_p^d of the heuristic allocator, m/rad (default: %(default)s)",
    )
    parser.add_argument(
        "--force-limit",
        type=number(float, 0, above=True),
        default=PlannerConfig().force_limit_n,
        help="ceiling on any robot's push force, N; each robot reports its own limit (default: %(default)s)",
    )
    parser.add_argument(
        "--rate", type=number(float, 0, above=True), default=100.0, help="planning rate, Hz of simulated time"
    )
    parser.add_argument(
        "--lambda",
        dest="lambda_per_s",
        type=number(float, 0, above=True),
        default=AdaptiveGains().lambda_per_s,
        help="composite error gain lambda, 1/s",
    )
    parser.add_argument(
        "--path-room",
        type=number(float, 0),
        default=GoalRules().room_m,
        help="a goal's way keeps the object this far from every obstacle, m: a robot's depth at a face "
        "(default: %(default)s, the A1's length)",
    )
    parser.add_argument(
        "--report-timeout",
        type=number(float, 0, above=True),
        default=CoordinatorConfig().report_timeout_s,
        help="seconds to wait for a robot's report the tick promises before planning without it (default: "
        f"{CoordinatorConfig().report_timeout_s}: long, so that load never changes a lockstep run)",
    )
    parser.add_argument(
        "--wait-timeout",
        type=number(float, 0),
        default=CoordinatorConfig().wait_timeout_s,
        help="seconds to wait for the simulator before giving up "
        f"(default: {CoordinatorConfig().wait_timeout_s:g})",
    )
    add_session_args(parser)
    add_logging_args(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    setup_logging(args.log_level, "coordinator")
    log = logging.getLogger("coordinator")
    try:
        task = load_task(resolve(args.scenario))
        planner = PlannerConfig(
            controller=args.controller,
            allocator=args.allocator,
            force_limit_n=args.force_limit,
            heuristic_gain_m_per_rad=args.heuristic_gain,
            gains=AdaptiveGains(lambda_per_s=args.lambda_per_s),
            face_rules=FaceRules() if args.face_changes == "on" else None,
            steering=SteeringRules() if args.steering == "on" else None,
            goal_rules=GoalRules(room_m=args.path_room),
        )
        config = CoordinatorConfig(
            rate_hz=args.rate, wait_timeout_s=args.wait_timeout, report_timeout_s=args.report_timeout
        )
        options = options_from_args(args)
    except FieldError as exc:
        log.error("%s", exc)
        return 2
    node = CoordinatorNode(task, planner, options, config)
    on_stop_signal(node.stop)
    try:
        node.run()
    except CoordinatorExit as exc:
        log.error("%s", exc)
        return 1
    finally:
        node.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
