"""``quadteam agent --id r1``: one robot's agent; it spawns its robot and controls it.

With ``--scenario``, the robot's face, offset, start and join and leave times come from that scenario's robot
of the same id. ``--id auto --scenario S`` drives the first robot of S that no other agent holds, or, with
every one held, joins as an extra robot that the coordinator places (``robot_agent/claim.py``): replicas of
one container need no hand-written ids.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time

from protocol.errors import FieldError
from protocol.messages import WorldInfo
from protocol.process import Parser, add_logging_args, number, number_list, on_stop_signal, setup_logging
from protocol.scenario import RobotSpec, Roster, TrajectorySpec, load_roster, load_task
from protocol.schema import UNPLACED
from protocol.session import SessionOptions, add_session_args, options_from_args
from protocol.timeouts import INPUT_TIMEOUT_S, WORLD_WAIT_S
from protocol.trajectory import Trajectory
from robot_agent.claim import AUTO_ID, extra_id, first_free, ids_in_use, standby_pose
from robot_agent.kinds import KIND_NAMES
from robot_agent.node import AgentConfig, AgentExit, AgentNode, SpawnRefused
from robot_agent.safety import SafetyConfig
from scenarios import resolve

WORLD_PROBE_PERIOD_S = 0.5
"""between looks for a simulator, s, while an extra robot waits for one to place it"""

# where the robot is and when it joins: from these flags, or from the scenario with --scenario
PLACEMENT = {"face": "-x", "offset": 0.0, "start": (0.0, 0.0, 0.0), "join_at": 0.0, "leave_at": None}


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="quadteam agent", description=__doc__)
    parser.add_argument(
        "--id",
        required=True,
        help=f"robot id, [a-z][a-z0-9_]*, unique in the team; '{AUTO_ID}': the first free one of --scenario",
    )
    parser.add_argument(
        "--scenario",
        help="a scenario file or built-in name: the robot's face, offset, start, join and leave times come "
        "from its robot of this id (needed by --id auto)",
    )
    parser.add_argument("--robot", default="a1", choices=KIND_NAMES, help="robot kind (default: a1)")
    parser.add_argument(
        "--face",
        choices=("-x", "+x", "-y", "+y"),
        help="assigned face (default: -x with --offset; with neither, the coordinator places the robot)",
    )
    parser.add_argument("--offset", type=number(), help="assigned offset along the face, m (default: 0)")
    parser.add_argument(
        "--start",
        type=number_list(number(), 3, "x,y,yaw"),
        help="start pose x,y,yaw (m, m, rad; default: 0,0,0); a negative x as --start -1.3,0,0 or "
        "--start=-1.3,0,0",
    )
    parser.add_argument(
        "--join-at",
        type=number(float, 0),
        help="simulated time to join the world at, s (default: 0, at once)",
    )
    parser.add_argument(
        "--leave-at", type=number(float, 0), help="simulated time to leave the team at, s (default: never)"
    )
    parser.add_argument(
        "--wait-timeout",
        type=number(float, 0),
        default=WORLD_WAIT_S,
        help=f"seconds to look for a simulator before giving up (default: {WORLD_WAIT_S:g}); once found, "
        "the agent waits to be spawned as long as the simulator is alive",
    )
    parser.add_argument(
        "--input-timeout",
        type=number(float, 0, above=True),
        default=INPUT_TIMEOUT_S,
        help="seconds to wait for a state or the allocation a tick names before acting without it "
        f"(default: {INPUT_TIMEOUT_S}: long, so that load never changes a lockstep run)",
    )
    parser.add_argument(
        "--max-allocation-age",
        type=number(float, 0, above=True),
        default=SafetyConfig().max_allocation_age_s,
        help="simulated seconds after which an allocation is stale and the robot holds a safe stance "
        f"instead (default: {SafetyConfig().max_allocation_age_s})",
    )
    add_session_args(parser)
    add_logging_args(parser)
    return parser


def _config(args: argparse.Namespace, robot: RobotSpec | None) -> AgentConfig:
    """The agent's config from the flags, placed as ``robot`` says when it comes from a scenario."""
    if robot is None:
        placement = {name: getattr(args, name) for name in PLACEMENT}
        named = placement["face"] is not None or placement["offset"] is not None
        placement = {n: PLACEMENT[n] if v is None else v for n, v in placement.items()}
        if not named:  # no place of its own: the coordinator gives it one
            placement["face"] = UNPLACED
    else:
        placement = {"face": robot.face, "offset": robot.offset_m, "start": robot.start,
                     "join_at": robot.join_at_s, "leave_at": robot.leave_at_s}  # fmt: skip
    return AgentConfig(
        robot_id=robot.id if robot is not None else args.id,
        kind=args.robot,
        face=placement["face"],
        offset_m=placement["offset"],
        start=placement["start"],
        join_at_s=placement["join_at"],
        leave_at_s=placement["leave_at"],
        wait_timeout_s=args.wait_timeout,
        input_timeout_s=args.input_timeout,
        safety=SafetyConfig(max_allocation_age_s=args.max_allocation_age),
    )


def _drive(config: AgentConfig, options: SessionOptions, stopped: threading.Event) -> None:
    """Run one agent until the run ends or a stop signal (which sets ``stopped``); raises AgentExit."""
    node = AgentNode(config, options)

    def stop() -> None:
        stopped.set()
        node.stop()

    on_stop_signal(stop)
    try:
        node.run()
    finally:
        node.close()


def _extra_config(
    args: argparse.Namespace, scenario: Roster, taken: set[str], world: WorldInfo
) -> AgentConfig:
    """An extra robot beside ``scenario``'s (``robot_agent.claim``): a new id, no face, at a stand-by pose."""
    robot_id = extra_id(scenario, taken)
    index = len(taken - {r.id for r in scenario.robots})
    spec = load_task(resolve(args.scenario)).trajectory
    # a goal's way is the coordinator's: the extra stands behind the object where it is
    hold = TrajectorySpec(kind="line", times_s=(0.0, 1.0), points=(world.object_pose, world.object_pose))
    trajectory = Trajectory.from_spec(spec if spec is not None else hold)
    t_s = world.step * world.control_period_s
    start = standby_pose(trajectory, t_s, world.footprint_about_p, index)
    placement = {"face": UNPLACED, "offset": 0.0, "start": start, "join_at": 0.0, "leave_at": None}
    return _config(argparse.Namespace(**{**vars(args), **placement, "id": robot_id}), None)


def _drive_first_free(scenario: Roster, args: argparse.Namespace, options: SessionOptions) -> None:
    """Claim the first free robot of ``scenario`` and drive it; with none free, an extra robot; on losing a
    race for an id, take the next."""
    log = logging.getLogger("robot_agent")
    lost: set[str] = set()
    stopped = threading.Event()
    deadline = time.monotonic() + args.wait_timeout
    while not stopped.is_set():
        seen = ids_in_use(options)
        taken = seen.taken | lost
        robot = first_free(scenario, taken)
        if robot is not None:
            config = _config(args, robot)
            log.info("--id auto: driving robot %s of scenario %s", robot.id, scenario.name)
        elif seen.world is not None:
            config = _extra_config(args, scenario, taken, seen.world)
            log.info("--id auto: every robot of scenario %s has an agent; joining as %s at %s",
                     scenario.name, config.robot_id, [round(v, 3) for v in config.start])  # fmt: skip
        elif time.monotonic() < deadline:  # an extra is placed in the world: wait for a simulator to answer
            stopped.wait(WORLD_PROBE_PERIOD_S)
            continue
        else:
            ids = ", ".join(r.id for r in scenario.robots)
            raise AgentExit(
                f"every robot of scenario {scenario.name!r} ({ids}) already has an agent, and no simulator "
                f"answered in {args.wait_timeout:g} s to place an extra one"
            )
        try:
            _drive(config, options, stopped)
            return
        except AgentExit as exc:
            # the refusal says so; a probe of a session just opened may not see the world yet (via a router)
            taken_first = isinstance(exc, SpawnRefused) and exc.taken
            if stopped.is_set() or not (taken_first or config.robot_id in ids_in_use(options).in_world):
                raise
            log.info("another agent spawned robot %s first; looking for the next free robot", config.robot_id)
            lost.add(config.robot_id)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    setup_logging(args.log_level, f"agent[{args.id}]")
    log = logging.getLogger("robot_agent")
    given = [f"--{n.replace('_', '-')}" for n in PLACEMENT if getattr(args, n) is not None]
    try:
        if args.scenario is None and args.id == AUTO_ID:
            raise FieldError("--id", f"'{AUTO_ID}' needs --scenario, to know the robots to choose from")
        if args.scenario is not None and given:
            raise FieldError(", ".join(given), "given with --scenario, which sets them: give either")
        scenario = load_roster(resolve(args.scenario)) if args.scenario is not None else None
        robot = None
        if scenario is not None and args.id != AUTO_ID:
            robot = next((r for r in scenario.robots if r.id == args.id), None)
            if robot is None:
                ids = ", ".join(r.id for r in scenario.robots)
                raise FieldError("--id", f"scenario {scenario.name!r} has no robot {args.id!r} (has {ids})")
        config = _config(args, robot) if args.id != AUTO_ID else None
        options = options_from_args(args)
    except FieldError as exc:
        log.error("%s", exc)
        return 2
    try:
        if config is None:
            assert scenario is not None
            _drive_first_free(scenario, args, options)
        else:
            _drive(config, options, threading.Event())
    except AgentExit as exc:
        log.error("%s", exc)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
