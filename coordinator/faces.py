"""When a robot changes face, which robot, and to which face: the coordinator's decision (pure: no messages).

A push can only press along a face's inward normal, so a team on one face cannot move the object sideways,
nor pull it back when it has gone past its target; the allocation then leaves part of the wrench undone (its
residual, asked minus achieved). Static friction holds an object at rest whatever that part is, so the
error it leaves stays for good: the team must push from another side. The rule:

- **When**: the residual's force (object frame) has stayed above ``FaceRules.residual_n`` and, while the path
  moves within the next ``horizon_s``, above ``residual_share`` of the asked force (most of the push is
  missing, not a side part of it while the team gives the rest; once the path holds still any share counts: a
  side robot at its limit short of the breakaway force moves nothing, whatever the rest of the team gives; nor
  in the path's last ``final_s``: what the team leaves undone then is an error it will rest with, and a robot
  sent for it at once arrives as the object comes to rest, while it still slides and gives way to a push
  across) for ``persist_s`` of simulated time, while the object is more than ``error_m`` off its desired
  position the way that force would move it (a residual the tracking does without, as while a path turns and
  the object yaws into it, is no reason to move anyone); no robot is changing face, ``dwell_s`` has passed
  since the last change ended (so the team settles between changes and a change cannot chatter), and every
  robot the change sends can reach its new face before the run ends (its departure plus ``transit_s``): a
  robot still walking round at the end has only stopped pushing, and a face left half manned, once the path
  holds still, breaks the object away from one side only (random pusher scenario 17, 0.04 m off at the path's
  end: two of three robots sent from -x to -y, the last one 1.5 s behind the first, and the first alone turned
  the box 0.4 rad). Nor once the object rests within its goal's tolerance: the task asks no more, and robots
  sent round can only bump it out (random pusher course 5: 0.038 m off at rest, both pushers sent to +x for
  the 3 cm it had gone past; as the second arrived, the box went 0.12 m short).
- **To which face**: the one whose inward normal points most along the residual's force, if it points within
  ``max_angle_rad`` of it, a robot fits there (``coordinator.placement.offset_on_face``), no obstacle stands
  within ``FACE_ROOM_M`` of it (:func:`blocked_faces`: a robot sent there could not walk in, and would
  push from against the obstacle), and the rest of the path has a use for it (below); else the next. Once
  the path holds still, of the faces within ``max_angle_rad`` of the residual, the one whose push points
  most where the object must go (against its error) comes first: at rest the law asks the breakaway force
  in full along the faces pushed on and only in proportion across them (``coordinator.adaptive``), so the
  residual leans toward pulling against an overshoot (random course 18: resting 0.026 m past its goal and
  0.050 m beside it, both pushers went to +x for the 0.026 m, and the 0.050 m kept it out of tolerance).
- **How many**: as many as it takes, with the robots already there, to give ``spare_margin`` times the asked
  force's share along the new face's normal with their force limits, as many as fit there. An object at rest
  held by static friction moves only under the whole breakaway force, which one robot may not have (four
  pushers of 36 N on -x, a 12 kg box 0.07 m off sideways on mu 0.7: three must go to -y). Each goes to the
  best spot beside those already there; on a face that had nobody, those that no longer fit beside the
  first are placed again side by side with it, centred (two A1s fit on a 0.8 m face, but not beside one at
  its centre). They set off ``stagger_s`` apart, so that they walk round in file rather than into each
  other.
- **Which robots**: once the path holds still, any: static friction holds the object whatever the robots
  that leave gave. While it moves, those whose force the robots that stay on their face can take over
  (their limits less their forces cover it, with ``spare_margin``), each robot's force the most it gave
  over the last ``recall_s`` (a robot asked nothing for a moment, as while the desired position dips back
  and the law would pull, is still needed). That holds on a face the path has no use for too: a side push
  of a few newtons turns a sliding object's way, and the robot giving it alone holds the object on its
  path (random pusher scenario 14: the one robot on -y, giving 4 N, was sent to +y 8.5 s before the arc
  ended; the 17.6 kg box drifted 0.10 m to -y while it walked round, and it ended 0.102 m off where it had
  ended 0.017 m off without the change). Among those, first those on a face of no use, then the ones that
  gave least, then the ones nearest the new face (the shortest walk round), then by id: deterministic.
- **Until when**: a robot is in transit from the change until it pushes on the new face; the planner
  allocates it nothing meanwhile and the robots at work keep the object on track. The next change waits for
  every robot of this one, each for ``given_up_s`` after it set off at most: one that cannot get in (stuck
  beside a robot at the face, or behind an obstacle) walks on, but no longer holds back the rule.

The rest of the path: a face is of use while the path moves if its push points within ``max_angle_rad`` of
the way the object is to go, in the object's frame (the desired velocity turned by the desired yaw), at some
instant of the next ``horizon_s``. A residual while the path turns is often one the tracking works off by
yawing the object, and a robot that goes to the face it asks for would be on the wrong side for the rest of
the path (qp_vs_heuristic: sent from +y to -y at the turn, the box ended 0.73 m off against 0.02 m). Once
the path holds still, every face is of use, and in its last ``final_s`` every face is of use to go to.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from coordinator.placement import Place, Spacing, offset_on_face, side_by_side
from protocol.errors import check_finite
from protocol.geometry import face, faces_toward
from protocol.obstacles import Clearance, Obstacle, Rect
from protocol.schema import FACES

ROBOT_DEPTH_M = 0.6
"""how far out from a face a robot pushing it stands: the A1's length, the longest kind's, m"""
FACE_ROOM_M = 1.0
"""how far out from a face a robot needs the ground clear to walk in and push there: an A1 stands 0.6 m
deep, lines up 0.75 m out, and keeps 0.3 m from an obstacle as it walks (``robot_agent.route``), m"""


def blocked_faces(
    footprint_about_p: tuple[float, ...],
    pose: tuple[float, float, float],
    obstacles: Sequence[Obstacle],
    depth_m: float = FACE_ROOM_M,
) -> frozenset[str]:
    """The faces of the footprint at ``pose`` (x, y, yaw of p) with an obstacle less than ``depth_m`` out
    from them, along their whole length: no robot can stand there to push."""
    if not obstacles:
        return frozenset()
    return frozenset(
        name
        for name in FACES
        if Clearance([face_strip(footprint_about_p, name, depth_m)], obstacles).hit(*pose) is not None
    )


def face_strip(footprint_about_p: tuple[float, ...], name: str, depth_m: float) -> Rect:
    """The ground ``depth_m`` out from face ``name`` along its whole length, where robots pushing it stand
    (x_min, x_max, y_min, y_max about p, body frame, m)."""
    x0, x1, y0, y1 = footprint_about_p[:4]
    strips = {"-x": (x0 - depth_m, x0, y0, y1), "+x": (x1, x1 + depth_m, y0, y1),
              "-y": (x0, x1, y0 - depth_m, y0), "+y": (x0, x1, y1, y1 + depth_m)}  # fmt: skip
    return strips[name]


@dataclass(frozen=True, slots=True)
class FaceRules:
    """When the coordinator moves a robot to another face (N, s, rad)."""

    residual_n: float = 4.0
    """the force the allocation must leave undone for a change, N"""
    residual_share: float = 0.5
    """and, while the path moves, at least this share of the asked force"""
    error_m: float = 0.03
    """how far off its desired position the object must be, along that force, m"""
    persist_s: float = 1.5
    """for this long without a break, s of simulated time"""
    dwell_s: float = 2.0
    """after a change ends, before the next may start, s"""
    max_angle_rad: float = 1.0
    """the new face's normal within this angle of the residual's force"""
    spare_margin: float = 1.2
    """the robots staying on a face must have this many times the leaving robot's force to spare"""
    horizon_s: float = 5.0
    """how far ahead of now the path's use for a face is looked at, s"""
    stagger_s: float = 1.5
    """between the departures of robots sent to one face together, s"""
    recall_s: float = 5.0
    """how far back the most a robot gave counts as its force when the rule asks whether others can take it
    over: a robot asked nothing for a moment, as while the law would pull the object back, is not free, s"""
    transit_s: float = 8.0
    """how long a robot sent to another face takes to push there, s: about a walk half round and an
    engagement; a change whose last robot would not arrive before the run ends does not start"""
    given_up_s: float = 20.0
    """how long after it set off a robot that does not push on its new face yet stops holding back the next
    change, s: one stuck beside another robot, or behind an obstacle, would otherwise stop every later
    change; it walks on, and pushes once it gets there"""
    final_s: float = 10.0
    """how long before the path comes to rest the rule sends robots for the error it will rest with, s:
    about a transit, so that they push as the object comes to rest"""

    def __post_init__(self) -> None:
        check_finite(self, self.__dataclass_fields__)


@dataclass(frozen=True, slots=True)
class Member:
    """A robot as the face rule sees it this tick."""

    robot_id: str
    face: str
    offset_m: float
    """its nominal place along the face, m"""
    pushing: bool
    force_n: float
    """what it was allocated this tick, N"""
    limit_n: float
    width_m: float


@dataclass(frozen=True, slots=True)
class FaceChange:
    """A robot sent from one face to another, at simulated time ``sim_time_s``."""

    robot_id: str
    from_face: str
    place: Place
    sim_time_s: float


class FaceChanger:
    """The rule's state: since when the residual has been large, the robots in transit, when the last change
    ended."""

    def __init__(
        self, rules: FaceRules, footprint: tuple[float, ...], spacing: Spacing, run_end_s: float = math.inf
    ) -> None:
        self.rules = rules
        self.run_end_s = run_end_s
        self.footprint = footprint
        self.spacing = spacing
        self.in_transit: dict[str, FaceChange] = {}
        """the robots of the last change that do not push on their new face yet, departed or not"""
        self._queued: list[FaceChange] = []
        """the robots of the last change that have not set off yet, each at its ``sim_time_s``"""
        self._large_since: float | None = None
        self._ended_at = -math.inf
        self._given: dict[str, deque[tuple[float, float]]] = {}
        """each robot's forces over the last ``recall_s``: (sim_time_s, force_n), oldest first"""
        self.given_up: list[FaceChange] = []
        """the changes whose robot did not push on its new face ``given_up_s`` after it set off, newest
        last (the planner says so and clears it)"""

    def arrived(self, robot_id: str, sim_time_s: float) -> None:
        """A robot in transit pushes on its new face (or is gone): its change has ended."""
        if self.in_transit.pop(robot_id, None) is not None:
            self._ended_at = sim_time_s

    def update(
        self,
        sim_time_s: float,
        asked_body: np.ndarray,
        residual_body: np.ndarray,
        error_body: np.ndarray,
        seats: Sequence[Member],
        path_ahead: Callable[[float, float], np.ndarray],
        blocked: frozenset[str] = frozenset(),
        at_goal: bool = False,
        rest_in_s: float = math.inf,
    ) -> tuple[FaceChange, ...]:
        """The changes to make after this tick's allocation, asked ``asked_body`` (3,: N, N, N m), left
        ``residual_body`` of it undone with the object's position off its desired one by ``error_body``
        (2,: q - q_d, m), all object frame (none, mostly). ``path_ahead(t0, t1)``: the unit directions
        (k, 2) the path moves the object in over [t0, t1], each in the object's desired frame then (none,
        (0, 2), where it holds still). ``blocked``: faces no robot can be sent to (:func:`blocked_faces`).
        ``at_goal``: the path holds still and the object rests within its goal's tolerance, which is all the
        task asks: no change starts (those under way go on). ``rest_in_s``: how long until the path holds
        still for good, s (inf: not known)."""
        present = {s.robot_id for s in seats}
        for robot_id in [r for r in self.in_transit if r not in present]:
            self.arrived(robot_id, sim_time_s)
        for change in [
            c for c in self.in_transit.values() if sim_time_s - c.sim_time_s >= self.rules.given_up_s
        ]:
            self.arrived(change.robot_id, sim_time_s)
            self.given_up.append(change)
        self._remember(sim_time_s, seats)
        due = tuple(c for c in self._queued if c.sim_time_s <= sim_time_s + 1e-9 and c.robot_id in present)
        self._queued = [c for c in self._queued if c.sim_time_s > sim_time_s + 1e-9 and c.robot_id in present]
        if due:
            return due
        force = np.asarray(residual_body, float)[:2]
        size = float(np.linalg.norm(force))
        share = size / max(float(np.linalg.norm(np.asarray(asked_body, float)[:2])), 1e-9)
        behind = -float(np.asarray(error_body, float)[:2] @ force) / size if size > 0 else 0.0
        if at_goal or size <= self.rules.residual_n or behind <= self.rules.error_m:
            self._large_since = None
            return ()
        ahead = None
        # an error across the push the team leaves undone in the path's last moments is one it will rest
        # with: a robot sent for it now pushes as the object comes to rest, while it still slides
        ending = rest_in_s <= self.rules.final_s
        if share < self.rules.residual_share and not ending:
            ahead = path_ahead(sim_time_s, sim_time_s + self.rules.horizon_s)
            if len(ahead) > 0:
                self._large_since = None  # a side part of a push the team gives, while the path moves
                return ()
        if self._large_since is None:
            self._large_since = sim_time_s
        if (
            self.in_transit
            or sim_time_s - self._large_since < self.rules.persist_s - 1e-9
            or sim_time_s - self._ended_at < self.rules.dwell_s - 1e-9
        ):
            return ()
        if ahead is None:
            ahead = path_ahead(sim_time_s, sim_time_s + self.rules.horizon_s)
        # at rest, where the object must go: the face the residual leans to need not be the one it asks
        toward = -np.asarray(error_body, float)[:2] if len(ahead) == 0 else None
        changes = self._choose(
            np.asarray(asked_body, float)[:2], force, seats, sim_time_s, ahead, blocked, ending, toward
        )
        if changes and changes[-1].sim_time_s + self.rules.transit_s > self.run_end_s:
            return ()  # it could not end before the run does
        self.in_transit = {c.robot_id: c for c in changes}
        self._queued = list(changes[1:])
        if changes:
            self._large_since = None
        return changes[:1]

    def _choose(
        self,
        asked: np.ndarray,
        force: np.ndarray,
        seats: Sequence[Member],
        sim_time_s: float,
        ahead: np.ndarray,
        blocked: frozenset[str],
        ending: bool = False,
        toward: np.ndarray | None = None,
    ) -> tuple[FaceChange, ...]:
        """The face and robots of the module docstring's rule, for an ``asked`` force (2,) of which ``force``
        (2,) is left undone, the path moving along ``ahead`` (k, 2): as many robots as it takes, with those
        already there, to give the asked force's share along the face's normal (``spare_margin`` times it),
        as many as fit there. ``ending``: the path comes to rest soon, and any face has a use then.
        ``toward`` (2,): where the object must go, once the path holds still; of the faces within
        ``max_angle_rad`` of the residual, the one whose push points most along it is tried first."""
        cos_max = math.cos(self.rules.max_angle_rad)
        direction = force / float(np.linalg.norm(force))
        alignment = {name: float(face(self.footprint, name).normal @ direction) for name in FACES}
        of_use = {name: len(ahead) == 0 or float(np.max(ahead @ face(self.footprint, name).normal)) >= cos_max
                  for name in FACES}  # fmt: skip
        order = [name for name in faces_toward(self.footprint, direction) if alignment[name] >= cos_max]
        if toward is not None and float(np.linalg.norm(toward)) > 0:
            first = faces_toward(self.footprint, toward)
            order.sort(key=first.index)
        for name in order:
            if not (of_use[name] or ending) or name in blocked:
                continue
            normal = face(self.footprint, name).normal
            there = sum(s.limit_n for s in seats if s.face == name and s.pushing)
            needed = self.rules.spare_margin * max(float(normal @ asked), float(normal @ force)) - there
            candidates = [s for s in seats if s.face != name and s.pushing]
            candidates.sort(
                key=lambda s: (of_use[s.face], round(self._gives(s), 6), self._walk_m(s, name), s.robot_id)
            )
            changes: list[FaceChange] = []
            movers: list[Member] = []
            placed = list(seats)
            free = not any(s.face == name for s in seats)
            for mover in candidates:
                leaving = {c.robot_id for c in changes} | {mover.robot_id}
                if not self._may_leave(mover, seats, leaving, still=len(ahead) == 0):
                    continue
                others = [
                    (Place(s.face, s.offset_m), s.width_m) for s in placed if s.robot_id != mover.robot_id
                ]
                margin, offset = offset_on_face(self.footprint, name, others, mover.width_m, self.spacing)
                departs = sim_time_s + len(changes) * self.rules.stagger_s
                if margin < -1e-9:
                    row = self._row(name, [*movers, mover]) if free else None
                    if row is None:
                        break  # the face is full
                    changes = [replace(c, place=Place(name, row[c.robot_id])) for c in changes]
                    offset = row[mover.robot_id]
                changes.append(FaceChange(mover.robot_id, mover.face, Place(name, offset), departs))
                movers.append(mover)
                moved = {c.robot_id: c.place.offset_m for c in changes}
                placed = [s if s.robot_id not in moved else replace(s, face=name, offset_m=moved[s.robot_id])
                          for s in placed]  # fmt: skip
                needed -= mover.limit_n
                if needed <= 0.0:
                    break
            if changes:
                return tuple(changes)
        return ()

    def _row(self, name: str, movers: Sequence[Member]) -> dict[str, float] | None:
        """Each of ``movers``' offsets (m) on the free face ``name``, side by side (``side_by_side``), in the
        order their places project on it, so that their ways in do not cross; None if they do not fit."""
        f = face(self.footprint, name)
        along = {m.robot_id: float((face(self.footprint, m.face).point(m.offset_m) - f.centre) @ f.tangent)
                 for m in movers}  # fmt: skip
        order = sorted(movers, key=lambda m: (along[m.robot_id], m.robot_id))
        row = side_by_side(self.footprint, name, [m.width_m for m in order], self.spacing)
        return None if row is None else {m.robot_id: d for m, d in zip(order, row, strict=True)}

    def _may_leave(self, mover: Member, seats: Sequence[Member], leaving: set[str], still: bool) -> bool:
        """Whether ``mover`` may leave its face: the path holds ``still`` from now on, or the robots staying
        on it (all but ``leaving``) can take over the force of those that leave it, each robot's force the
        most it gave over the last ``recall_s``; on a face the path has no use for as on any other."""
        if still:
            return True
        on_face = [s for s in seats if s.face == mover.face and s.pushing]
        spare = sum(s.limit_n - self._gives(s) for s in on_face if s.robot_id not in leaving)
        gone = sum(self._gives(s) for s in on_face if s.robot_id in leaving)
        return spare >= self.rules.spare_margin * gone

    def _remember(self, sim_time_s: float, seats: Sequence[Member]) -> None:
        """Keep this tick's forces, and those of the last ``recall_s`` of the robots still here."""
        present = {s.robot_id for s in seats}
        self._given = {robot_id: given for robot_id, given in self._given.items() if robot_id in present}
        for seat in seats:
            given = self._given.setdefault(seat.robot_id, deque())
            given.append((sim_time_s, seat.force_n))
            while given[0][0] < sim_time_s - self.rules.recall_s - 1e-9:
                given.popleft()

    def _gives(self, seat: Member) -> float:
        """The most ``seat`` gave over the last ``recall_s`` (N)."""
        return max((force for _, force in self._given.get(seat.robot_id, ())), default=seat.force_n)

    def _walk_m(self, seat: Member, name: str) -> float:
        """How far apart the robot's place and the new face's centre are, round the footprint (m): adjacent
        faces before the opposite one."""
        here = face(self.footprint, seat.face).point(seat.offset_m)
        there = face(self.footprint, name).centre
        return float(np.abs(here - there).sum())
