"""Which robot of a scenario an agent started with ``--id auto`` drives: the first one nobody holds.

Replicas of one container (``docker compose up --scale agent=3``) start alike, so each must find its own
robot. An agent looks at the ids in use (the agents' liveliness tokens, and the robots in the world) and takes
the first robot of the scenario that is free, with that robot's face, offset, start and join time. Two
replicas that look at the same moment may pick the same robot: the simulator spawns one and refuses the
other, which then looks again and takes the next free robot. The simulator is the only arbiter, so no two
agents ever drive the same robot.

A replica that finds every robot of the scenario held (``--scale`` beyond the scenario's team, or after the
start) joins as an extra robot: the first id ``r1``, ``r2``, ... that neither the scenario nor anyone holds,
no face of its own (the coordinator places it, ``coordinator.placement``), spawned at once at a stand-by pose
(:func:`standby_pose`) behind the object, from where walking straight to its face does not cross the object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from protocol.codec import decode
from protocol.geometry import face, faces_toward, rotation
from protocol.messages import WorldInfo
from protocol.scenario import RobotSpec, Roster
from protocol.session import SessionOptions, open_session
from protocol.trajectory import Trajectory

AUTO_ID = "auto"
PROBE_TIMEOUT_S = 1.0
EXTRA_ID_PREFIX = "r"
STANDBY_BEHIND_M = 1.2
"""how far behind the object's trailing face an extra robot is spawned, m: clear of the robots pushing there
(an A1 pushing stands about 0.35 m from the face, and is 0.5 m long)"""
STANDBY_SPACING_M = 0.8
"""between the stand-by points of extras spawned side by side, m (wider than an A1 is long)"""


@dataclass(frozen=True, slots=True)
class InUse:
    """What a probe of the team sees: the ids whose agent holds a liveliness token, the ids of the robots in
    the world, and the world's description (None when no simulator answered)."""

    held: frozenset[str]
    in_world: frozenset[str]
    world: WorldInfo | None

    @property
    def taken(self) -> set[str]:
        return set(self.held | self.in_world)


def ids_in_use(options: SessionOptions) -> InUse:
    """Who holds which robot id, and the world, as seen right now.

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
        world: WorldInfo | None = None
        for reply in session.get(keys.world_info, timeout=PROBE_TIMEOUT_S):
            if reply.ok is not None:
                world = decode(reply.ok.payload.to_bytes(), WorldInfo)
                in_world |= set(world.robots)
    finally:
        session.close()
    return InUse(frozenset(held), frozenset(in_world), world)


def first_free(scenario: Roster, taken: set[str]) -> RobotSpec | None:
    """The first robot of ``scenario`` (in file order) whose id is not in ``taken``."""
    return next((robot for robot in scenario.robots if robot.id not in taken), None)


def extra_id(scenario: Roster, taken: set[str]) -> str:
    """The id of an extra robot: the first ``r<n>`` (n = 1, 2, ...) neither ``scenario`` nor ``taken`` has."""
    used = taken | {r.id for r in scenario.robots}
    ids = (f"{EXTRA_ID_PREFIX}{n}" for n in range(1, len(used) + 2))
    return next(i for i in ids if i not in used)


def standby_pose(
    trajectory: Trajectory, t_s: float, footprint_about_p: tuple[float, ...], index: int
) -> tuple[float, float, float]:
    """Where the ``index``-th extra robot (0, 1, ...) is spawned at time ``t_s``: (x, y, yaw), m, m, rad.

    Behind the face the desired motion pushes on (the face whose inward normal points most along the way to
    go, ``Trajectory.way_to_go``, at ``t_s``; once the path has ended, -x), ``STANDBY_BEHIND_M`` out from
    its centre, facing the object; extras alternate to either side of that line, ``STANDBY_SPACING_M``
    apart. Placed from the desired pose
    q_d(t_s): the object is near it while the team tracks, and the agent does not see the object before it is
    spawned.
    """
    sample = trajectory.sample(t_s)
    x, y, yaw = (float(v) for v in sample.q)
    heading = rotation(yaw).T @ trajectory.way_to_go(t_s, sample.q)
    if float(np.linalg.norm(heading)) < 1e-9:  # the path has ended: behind the object's -x face
        heading = np.array([1.0, 0.0])
    trailing = faces_toward(footprint_about_p, heading)[0]
    f = face(footprint_about_p, trailing)
    side = (index + 1) // 2 * (1 if index % 2 else -1)
    point_body = f.centre - STANDBY_BEHIND_M * f.normal + side * STANDBY_SPACING_M * f.tangent
    px, py = np.array([x, y]) + rotation(yaw) @ point_body
    facing = rotation(yaw) @ f.normal
    return (float(px), float(py), math.atan2(float(facing[1]), float(facing[0])))
