"""``quadteam sim SCENARIO``: the MuJoCo world of a scenario, the only holder of ground truth."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from protocol.course import check_path_clear
from protocol.errors import FieldError
from protocol.process import Parser, add_logging_args, number, on_stop_signal, setup_logging
from protocol.scenario import load_scenario
from protocol.session import add_session_args, options_from_args
from protocol.timeouts import JOIN_GRACE_S, MAX_MISSES, STARTUP_GRACE_S, TICK_DEADLINE_S
from scenarios import resolve
from simulator.lockstep import add_lockstep_arg
from simulator.node import SimulatorConfig, SimulatorNode
from simulator.video import open_video


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="quadteam sim", description=__doc__)
    parser.add_argument("scenario", help="a scenario file, or the name of a built-in scenario")
    parser.add_argument("--seed", type=number(int, 0), help="override the scenario's seed")
    parser.add_argument(
        "--duration",
        type=number(float, 0, above=True),
        help="override the scenario's duration, s of simulated time",
    )
    parser.add_argument("--realtime", action="store_true", help="pace to the wall clock, no lockstep barrier")
    add_lockstep_arg(parser)
    parser.add_argument(
        "--deadline",
        type=number(float, 0, above=True),
        default=TICK_DEADLINE_S,
        help="lockstep: wall-clock seconds a participant has to answer a tick "
        f"(default: {TICK_DEADLINE_S:g})",
    )
    parser.add_argument(
        "--max-misses",
        type=number(int, 1),
        default=MAX_MISSES,
        help="lockstep: consecutive missed deadlines before a participant is dropped "
        f"(default: {MAX_MISSES})",
    )
    parser.add_argument(
        "--startup-timeout",
        type=number(float, 0),
        default=STARTUP_GRACE_S,
        help="seconds the start waits for an expected participant that never showed a liveliness token, "
        "counted from the last time another appeared, asked to spawn or went; one whose token is there is "
        f"waited for, one whose token went is not (default: {STARTUP_GRACE_S:g})",
    )
    parser.add_argument(
        "--join-timeout",
        type=number(float, 0),
        default=JOIN_GRACE_S,
        help="seconds a join the scenario schedules mid-run waits for a robot whose agent shows no "
        f"liveliness token (default: {JOIN_GRACE_S:g})",
    )
    parser.add_argument(
        "--expect",
        action="append",
        default=[],
        metavar="ID",
        help="a participant (coordinator) or observer (recorder) to wait for before starting; repeatable",
    )
    parser.add_argument(
        "--video",
        type=Path,
        metavar="PATH",
        help="render the run offscreen to this mp4 (needs EGL and imageio-ffmpeg; see simulator/video.py)",
    )
    add_session_args(parser)
    add_logging_args(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    setup_logging(args.log_level, "simulator")
    log = logging.getLogger("simulator")
    try:
        written = load_scenario(resolve(args.scenario))
        check_path_clear(written)
        scenario = written.with_overrides(seed=args.seed, duration_s=args.duration)
        config = SimulatorConfig(
            realtime=args.realtime,
            lockstep=args.lockstep,
            deadline_s=args.deadline,
            max_misses=args.max_misses,
            startup_timeout_s=args.startup_timeout,
            join_timeout_s=args.join_timeout,
            expect_nodes=tuple(args.expect),
        )
        options = options_from_args(args)
    except FieldError as exc:
        log.error("%s", exc)
        return 2
    node = SimulatorNode(scenario, options, config)
    on_stop_signal(node.stop)
    video = open_video(node.sim, args.video) if args.video else None
    if video is not None:
        node.on_tick = video.on_tick
    try:
        stats = node.run(scenario.duration_s)
        log.info("done: %s", {k: round(v, 3) for k, v in stats.as_dict().items()})
    finally:
        if video is not None:
            video.close()
        node.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
