"""Which robot of a scenario an agent started with ``--id auto`` drives: the first one nobody holds.

Replicas of one container (``docker compose up --scale agent=3``) start alike, so each must find its own
robot. An agent looks at the ids in use (the agents' liveliness tokens, and the robots in the world) and takes
the first robot of the scenario that is free, with that robot's face, offset, start and join time. Two
replicas that look at the same moment may pick the same robot: the simulator spawns one and refuses the
other, which then looks again and takes the next free robot. The simulator is the only arbiter, so no two
agents ever drive the same robot.
"""

from __future__ import annotations

from protocol.codec import decode
from protocol.messages import WorldInfo
from protocol.scenario import RobotSpec, Roster
from protocol.session import SessionOptions, open_session

AUTO_ID = "auto"
PROBE_TIMEOUT_S = 1.0


def ids_in_use(options: SessionOptions) -> tuple[set[str], set[str]]:
    """(ids whose agent holds a liveliness token, ids of robots in the world) as seen right now.

    A short session of its own, so that looking declares nothing in the team's name.
    """
    keys = options.keys
    session = open_session(options)
    try:
        held = {
            keys.participant_of(str(reply.ok.key_expr))
            for reply in session.liveliness().get(keys.all_robots_alive, timeout=PROBE_TIMEOUT_S)
            if reply.ok is not None
        }
        in_world: set[str] = set()
        for reply in session.get(keys.world_info, timeout=PROBE_TIMEOUT_S):
            if reply.ok is not None:
                in_world |= set(decode(reply.ok.payload.to_bytes(), WorldInfo).robots)
    finally:
        session.close()
    return held, in_world


def first_free(scenario: Roster, taken: set[str]) -> RobotSpec | None:
    """The first robot of ``scenario`` (in file order) whose id is not in ``taken``."""
    return next((robot for robot in scenario.robots if robot.id not in taken), None)
