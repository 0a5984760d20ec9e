"""What a team looks like in Foxglove: a pure model from the team's messages to scene and plot messages.

:class:`TeamScene` is fed every message it is given (``on_message``) and keeps only the newest of each; a
frame (:meth:`TeamScene.frame`) draws that newest state:

- ``/scene`` (``foxglove.SceneUpdate``, frame ``world``): the object with its dropped loads, the desired pose
  as a translucent ghost, every robot in its real geometry at its measured joint angles (labelled, red when
  fallen), and each active robot's allocated force as an arrow whose head touches its contact point
  (0.01 m per N). Robots that leave are deleted.
- ``/scene/static``: the terrain patches (shaded by friction, the scenario's), the obstacles and the whole
  desired path.
- ``/tf`` (``foxglove.FrameTransforms``): ``world`` to ``object`` (the reference point p) and to each
  robot's ``<id>/base``, so the 3D panel can follow any of them.
- ``/object/pose`` (``foxglove.PoseInFrame``): the pose of p.
- ``/plots/tracking``, ``/plots/estimates``, ``/plots/forces``: JSON for the plot panels (see the schemas
  below; ``sim_time_s`` in each, to plot against simulated time).

The same model feeds the live view (``quadteam view``) and the export of a log (``quadteam export``); it
reads the scenario for the object's shape, the loads, the terrain and the path, as the recorder does.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from protocol.messages import (
    AgentStatus,
    Allocation,
    CoordinatorLog,
    EventKind,
    Message,
    ObjectState,
    PathPlan,
    RobotState,
    WorldEvent,
)
from protocol.obstacles import OBSTACLE_HEIGHT_M, ObstacleShape
from protocol.scenario import Scenario
from protocol.trajectory import Trajectory
from quadteam.view.shapes import RobotShapes

WORLD_FRAME = "world"
OBJECT_FRAME = "object"
ARROW_M_PER_N = 0.01
PATH_SAMPLES = 200
STALE_S = 1.0
"""a robot whose newest state is this much older (simulated time) than the object's has left the world"""

_OBJECT_RGBA = (0.80, 0.60, 0.35, 1.0)
_GHOST_RGBA = (0.30, 0.70, 1.00, 0.25)
_LOAD_RGBA = (0.35, 0.35, 0.40, 1.0)
_PATH_RGBA = (0.20, 0.50, 1.00, 1.0)
_FORCE_RGBA = (0.90, 0.15, 0.10, 1.0)
_CONTACT_RGBA = (1.00, 0.85, 0.10, 1.0)
_FALLEN_RGBA = (0.90, 0.10, 0.10, 1.0)
_LABEL_RGBA = (1.0, 1.0, 1.0, 1.0)
_OBSTACLE_RGBA = (0.55, 0.55, 0.60, 1.0)

TRACKING_SCHEMA: dict[str, Any] = {
    "type": "object",
    "title": "quadteam.Tracking",
    "properties": {
        "sim_time_s": {"type": "number"},
        "position_error_m": {"type": "number", "description": "|p - p_d|"},
        "yaw_error_rad": {"type": "number", "description": "yaw - yaw_d, wrapped to (-pi, pi]"},
        "desired": {"type": "object", "description": "x (m), y (m), yaw (rad) of p_d"},
        "measured": {"type": "object", "description": "x (m), y (m), yaw (rad) of p"},
    },
}
ESTIMATES_SCHEMA: dict[str, Any] = {
    "type": "object",
    "title": "quadteam.Estimates",
    "properties": {
        "sim_time_s": {"type": "number"},
        "mass_kg": {"type": "number", "description": "m_hat, theta_hat[0]"},
        "sliding_force_n": {"type": "number", "description": "the mu m g estimate, psi_hat[0]"},
        "theta_hat": {"type": "array", "items": {"type": "number"}},
        "psi_hat": {"type": "array", "items": {"type": "number"}},
    },
}
FORCES_SCHEMA: dict[str, Any] = {
    "type": "object",
    "title": "quadteam.Forces",
    "properties": {
        "sim_time_s": {"type": "number"},
        "robots": {
            "type": "object",
            "description": "per robot id: allocated_n and limit_n (the coordinator's), in_contact (0 or 1, "
            "as planned on), pushed_n (what its plate measures, from its status)",
        },
    },
}


def timestamp(stamp_ns: int) -> Timestamp:
    return Timestamp(sec=stamp_ns // 1_000_000_000, nsec=stamp_ns % 1_000_000_000)


def _color(rgba: tuple[float, float, float, float]) -> Color:
    r, g, b, a = rgba
    return Color(r=r, g=g, b=b, a=a)


def _yaw_quat(yaw_rad: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw_rad / 2), w=math.cos(yaw_rad / 2))


def _planar_pose(x: float, y: float, z: float, yaw_rad: float) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=_yaw_quat(yaw_rad))


def _wrap(angle_rad: float) -> float:
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))


STATIC_TOPIC = "/scene/static"
PROTOBUF_TOPICS: tuple[tuple[str, Any], ...] = (
    ("/scene", SceneUpdate),
    (STATIC_TOPIC, SceneUpdate),
    ("/tf", FrameTransforms),
    ("/object/pose", PoseInFrame),
)
"""every topic with a Foxglove schema and its message type, for the live channels and the export alike"""
JSON_TOPICS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("/plots/tracking", TRACKING_SCHEMA),
    ("/plots/estimates", ESTIMATES_SCHEMA),
    ("/plots/forces", FORCES_SCHEMA),
)
"""every plot topic and its JSON Schema"""


@dataclass(frozen=True, slots=True)
class SceneFrame:
    """One frame's messages; a plot is None until its source has spoken."""

    scene: SceneUpdate
    transforms: FrameTransforms
    object_pose: PoseInFrame | None
    tracking: dict[str, Any] | None
    estimates: dict[str, Any] | None
    forces: dict[str, Any] | None

    def messages(self) -> list[tuple[str, Any]]:
        """(topic, message) for every message the frame has: Foxglove messages, and dicts for the plots."""
        found = [("/scene", self.scene), ("/tf", self.transforms), ("/object/pose", self.object_pose),
                 ("/plots/tracking", self.tracking), ("/plots/estimates", self.estimates),
                 ("/plots/forces", self.forces)]  # fmt: skip
        return [(topic, message) for topic, message in found if message is not None]


def _path_points(trajectory: Trajectory) -> list[Point3]:
    """``PATH_SAMPLES`` points of the path of p, just above the ground."""
    times = np.linspace(trajectory.start_s, trajectory.end_s, PATH_SAMPLES)
    return [Point3(x=float(q[0]), y=float(q[1]), z=0.005) for q in (trajectory.sample(t).q for t in times)]


class TeamScene:
    """The newest state of a team, drawn on demand. ``shapes``: robot kind name -> its MJCF text."""

    def __init__(self, scenario: Scenario, mjcf_by_kind: Mapping[str, str]) -> None:
        self._scenario = scenario
        self._mjcf_by_kind = dict(mjcf_by_kind)
        self._shapes: dict[str, RobotShapes] = {}
        self._loads = sorted(scenario.events, key=lambda drop: drop.at_s)
        self._loads_dropped = 0
        self._object: ObjectState | None = None
        self._robots: dict[str, RobotState] = {}
        self._kinds: dict[str, str] = {}
        self._statuses: dict[str, AgentStatus] = {}
        self._allocation: Allocation | None = None
        self._log: CoordinatorLog | None = None
        self._plans: list[list[Point3]] = []
        """the coordinator's plans of the way to a goal, in order, as points to draw"""
        self._drawn: set[str] = set()
        self.unknown_kind = 0
        """robot states not drawn: their kind could not be told (no join event, no kind with their joint
        count), or their joint count is not their kind's"""

    # --- input -------------------------------------------------------------------------------------------

    def on_message(self, message: Message) -> None:
        """Keep ``message`` if it is one the scene draws; any other message is ignored."""
        if isinstance(message, ObjectState):
            self._object = message
        elif isinstance(message, RobotState):
            self._robots[message.robot_id] = message
        elif isinstance(message, AgentStatus):
            self._statuses[message.robot_id] = message
        elif isinstance(message, Allocation):
            self._allocation = message
        elif isinstance(message, CoordinatorLog):
            self._log = message
        elif isinstance(message, PathPlan):
            self._plans.append(_path_points(Trajectory.from_spec(message.trajectory())))
        elif isinstance(message, WorldEvent):
            self._on_event(message)

    def _on_event(self, event: WorldEvent) -> None:
        if event.kind == EventKind.ROBOT_JOINED:
            self._kinds[event.subject] = event.detail.split(" ", 1)[0]
        elif event.kind == EventKind.ROBOT_LEFT:  # a dropped robot stays in the world, damped
            for table in (self._robots, self._kinds, self._statuses):
                table.pop(event.subject, None)
        elif event.kind == EventKind.LOAD_DROPPED:
            self._loads_dropped = min(self._loads_dropped + 1, len(self._loads))

    @property
    def sim_time_s(self) -> float | None:
        """The simulated time of the newest object state; None before the first."""
        return None if self._object is None else self._object.sim_time_s

    # --- output ------------------------------------------------------------------------------------------

    def _obstacles(self, stamp: Timestamp) -> list[SceneEntity]:
        """The course's obstacles as they stand in the simulator's world (none: no entity)."""
        cubes, cylinders = [], []
        for obstacle in self._scenario.obstacles:
            half_x, half_y = obstacle.half_extents()
            at = _planar_pose(*obstacle.center, OBSTACLE_HEIGHT_M / 2, obstacle.yaw_rad)
            size = Vector3(x=2 * half_x, y=2 * half_y, z=OBSTACLE_HEIGHT_M)
            if obstacle.shape == ObstacleShape.CYLINDER:
                cylinders.append(CylinderPrimitive(pose=at, size=size, bottom_scale=1.0, top_scale=1.0,
                                                   color=_color(_OBSTACLE_RGBA)))  # fmt: skip
            else:
                cubes.append(CubePrimitive(pose=at, size=size, color=_color(_OBSTACLE_RGBA)))
        if not (cubes or cylinders):
            return []
        return [SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id="obstacles", cubes=cubes,
                            cylinders=cylinders)]  # fmt: skip

    def static(self, stamp_ns: int) -> SceneUpdate:
        """The terrain patches and the whole desired path: they do not change during a run."""
        stamp = timestamp(stamp_ns)
        patches = [
            CubePrimitive(
                pose=_planar_pose((x0 + x1) / 2, (y0 + y1) / 2, -0.001, 0.0),
                size=Vector3(x=x1 - x0, y=y1 - y0, z=0.002),
                color=_color(_friction_rgba(patch.friction)),
            )
            for patch in self._scenario.terrain
            for x0, x1, y0, y1 in (patch.region,)
        ]
        texts = [
            TextPrimitive(
                pose=_planar_pose((x0 + x1) / 2, (y0 + y1) / 2, 0.01, 0.0),
                billboard=True,
                font_size=14.0,
                scale_invariant=True,
                color=_color(_LABEL_RGBA),
                text=f"mu {patch.friction:g}",
            )
            for patch in self._scenario.terrain
            for x0, x1, y0, y1 in (patch.region,)
        ]
        terrain = SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id="terrain", cubes=patches, texts=texts)
        if self._scenario.trajectory is not None:
            points = _path_points(Trajectory.from_spec(self._scenario.trajectory))
            path = [self._path_entity(stamp, "path", [points])]
        else:  # the way is the coordinator's plans (``frame``): the goal stands, as a ghost
            assert self._scenario.goal is not None
            path = [self._ghost_entity(stamp, *self._scenario.goal.pose, name="goal")]
        return SceneUpdate(entities=[*self._obstacles(stamp), terrain, *path])

    @staticmethod
    def _path_entity(stamp: Timestamp, name: str, paths: list[list[Point3]]) -> SceneEntity:
        """``paths`` (from :func:`_path_points`) as lines seen from above, the last in the path's colour
        and the others faded."""
        lines = [
            LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=_planar_pose(0.0, 0.0, 0.0, 0.0),
                          thickness=3.0, scale_invariant=True, points=points,
                          color=_color(_PATH_RGBA if k == len(paths) - 1 else (*_PATH_RGBA[:3], 0.3)))
            for k, points in enumerate(paths)
        ]  # fmt: skip
        return SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id=name, lines=lines)

    def frame(self, stamp_ns: int) -> SceneFrame:
        """The newest state as scene, transform, pose and plot messages stamped ``stamp_ns``."""
        stamp = timestamp(stamp_ns)
        entities: list[SceneEntity] = []
        transforms: list[FrameTransform] = []
        object_pose = None
        if self._object is not None:
            x, y, yaw = self._object.pose
            entities.append(self._object_entity(stamp, x, y, yaw))
            transforms.append(_transform(stamp, OBJECT_FRAME, Vector3(x=x, y=y, z=0.0), _yaw_quat(yaw)))
            object_pose = PoseInFrame(
                timestamp=stamp, frame_id=WORLD_FRAME, pose=_planar_pose(x, y, 0.0, yaw)
            )
        if self._log is not None:
            entities.append(self._ghost_entity(stamp, *self._log.desired_pose))
        if self._plans:  # a goal's way, each plan the coordinator made: the newest is the one followed
            entities.append(self._path_entity(stamp, "plans", self._plans))
        drawn: set[str] = set()
        for robot_id, state in sorted(self._robots.items()):
            if self._object is not None and state.sim_time_s < self._object.sim_time_s - STALE_S:
                continue  # its departure was before this view started, or its event was missed
            entity = self._robot_entity(stamp, state)
            if entity is not None:
                entities.append(entity)
                drawn.add(robot_id)
                x, y, z = state.base_position
                w, qx, qy, qz = state.base_quat
                transforms.append(
                    _transform(
                        stamp, f"{robot_id}/base", Vector3(x=x, y=y, z=z), Quaternion(x=qx, y=qy, z=qz, w=w)
                    )
                )
        entities.append(self._forces_entity(stamp))
        deletions = [
            SceneEntityDeletion(timestamp=stamp, type=SceneEntityDeletionType.MatchingId, id=f"robot/{gone}")
            for gone in sorted(self._drawn - drawn)
        ]
        self._drawn = drawn
        return SceneFrame(
            scene=SceneUpdate(deletions=deletions, entities=entities),
            transforms=FrameTransforms(transforms=transforms),
            object_pose=object_pose,
            tracking=self._tracking(),
            estimates=self._estimates(),
            forces=self._forces(),
        )

    # --- entities ----------------------------------------------------------------------------------------

    def _object_entity(self, stamp: Timestamp, x: float, y: float, yaw: float) -> SceneEntity:
        obj = self._scenario.object
        height = obj.size[2]
        # the geometric centre lies at -reference_point from p, in the body frame
        cubes = [
            self._body_cube(
                x,
                y,
                yaw,
                (-obj.reference_point[0], -obj.reference_point[1], height / 2),
                obj.size,
                _OBJECT_RGBA,
            )
        ]
        for part in obj.parts:
            offset = (
                part.position[0] - obj.reference_point[0],
                part.position[1] - obj.reference_point[1],
                height / 2 + part.position[2],
            )
            cubes.append(self._body_cube(x, y, yaw, offset, part.size, _OBJECT_RGBA))
        for drop in self._loads[: self._loads_dropped]:
            offset = (
                drop.position[0] - obj.reference_point[0],
                drop.position[1] - obj.reference_point[1],
                height + drop.size[2] / 2,
            )
            cubes.append(self._body_cube(x, y, yaw, offset, drop.size, _LOAD_RGBA))
        return SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id="object", cubes=cubes)

    def _ghost_entity(
        self, stamp: Timestamp, x: float, y: float, yaw: float, name: str = "desired"
    ) -> SceneEntity:
        obj = self._scenario.object
        centre = (-obj.reference_point[0], -obj.reference_point[1], obj.size[2] / 2)
        cube = self._body_cube(x, y, yaw, centre, obj.size, _GHOST_RGBA)
        return SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id=name, cubes=[cube])

    @staticmethod
    def _body_cube(
        x: float,
        y: float,
        yaw: float,
        offset: tuple[float, float, float],
        size: tuple[float, float, float],
        rgba: tuple[float, float, float, float],
    ) -> CubePrimitive:
        """A box at ``offset`` (body frame of p, m) on an object whose p is at (x, y, yaw) in the world."""
        c, s = math.cos(yaw), math.sin(yaw)
        wx, wy = x + c * offset[0] - s * offset[1], y + s * offset[0] + c * offset[1]
        return CubePrimitive(
            pose=_planar_pose(wx, wy, offset[2], yaw),
            size=Vector3(x=size[0], y=size[1], z=size[2]),
            color=_color(rgba),
        )

    def _robot_entity(self, stamp: Timestamp, state: RobotState) -> SceneEntity | None:
        shapes = self._shapes_for(state)
        if shapes is None:
            self.unknown_kind += 1
            return None
        status = self._statuses.get(state.robot_id)
        fallen = status is not None and status.fallen
        try:
            primitives = shapes.primitives(state, tint=_FALLEN_RGBA if fallen else None)
        except ValueError:  # a state whose joints are not its kind's: counted, not drawn, the view goes on
            self.unknown_kind += 1
            return None
        x, y, z = state.base_position
        label = TextPrimitive(
            pose=Pose(position=Vector3(x=x, y=y, z=z + 0.25), orientation=Quaternion(x=0, y=0, z=0, w=1)),
            billboard=True,
            font_size=14.0,
            scale_invariant=True,
            color=_color(_LABEL_RGBA),
            text=state.robot_id if status is None else f"{state.robot_id} ({status.mode})",
        )
        return SceneEntity(
            timestamp=stamp,
            frame_id=WORLD_FRAME,
            id=f"robot/{state.robot_id}",
            cubes=primitives.cubes,
            spheres=primitives.spheres,
            cylinders=primitives.cylinders,
            texts=[label],
        )

    def _shapes_for(self, state: RobotState) -> RobotShapes | None:
        kind = self._kinds.get(state.robot_id)
        if kind is None:  # joined before the view started: tell the kind by its joint count
            kind = next(
                (k for k in self._mjcf_by_kind if self._shapes_of(k).joint_count == len(state.joint_q)), None
            )
            if kind is None:
                return None
            self._kinds[state.robot_id] = kind
        if kind not in self._mjcf_by_kind:
            return None
        return self._shapes_of(kind)

    def _shapes_of(self, kind: str) -> RobotShapes:
        if kind not in self._shapes:
            self._shapes[kind] = RobotShapes(self._mjcf_by_kind[kind])
        return self._shapes[kind]

    def _forces_entity(self, stamp: Timestamp) -> SceneEntity:
        arrows: list[ArrowPrimitive] = []
        spheres: list[SpherePrimitive] = []
        if self._allocation is not None and self._object is not None:
            x, y, yaw = self._object.pose
            c, s = math.cos(yaw), math.sin(yaw)
            height = min(0.5 * self._scenario.object.size[2], 0.15)
            for robot in self._allocation.robots:
                if not robot.active:
                    continue
                px, py = robot.contact_point_body
                wx, wy = x + c * px - s * py, y + s * px + c * py
                dx, dy = robot.direction_body
                heading = yaw + math.atan2(dy, dx)
                length = max(robot.force_n * ARROW_M_PER_N, 1e-3)
                tail = (wx - length * math.cos(heading), wy - length * math.sin(heading))
                arrows.append(
                    ArrowPrimitive(
                        pose=_planar_pose(tail[0], tail[1], height, heading),
                        shaft_length=0.8 * length,
                        shaft_diameter=0.02,
                        head_length=0.2 * length,
                        head_diameter=0.045,
                        color=_color(_FORCE_RGBA),
                    )
                )
                spheres.append(
                    SpherePrimitive(
                        pose=_planar_pose(wx, wy, height, 0.0),
                        size=Vector3(x=0.04, y=0.04, z=0.04),
                        color=_color(_CONTACT_RGBA),
                    )
                )
        return SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id="forces", arrows=arrows, spheres=spheres)

    # --- plots -------------------------------------------------------------------------------------------

    def _tracking(self) -> dict[str, Any] | None:
        if self._log is None:
            return None
        desired, measured = self._log.desired_pose, self._log.measured_pose
        return {
            "sim_time_s": self._log.sim_time_s,
            "position_error_m": math.hypot(measured[0] - desired[0], measured[1] - desired[1]),
            "yaw_error_rad": _wrap(measured[2] - desired[2]),
            "desired": dict(zip(("x", "y", "yaw"), desired, strict=True)),
            "measured": dict(zip(("x", "y", "yaw"), measured, strict=True)),
        }

    def _estimates(self) -> dict[str, Any] | None:
        if self._log is None:
            return None
        return {
            "sim_time_s": self._log.sim_time_s,
            "mass_kg": self._log.theta_hat[0],
            "sliding_force_n": self._log.psi_hat[0],
            "theta_hat": list(self._log.theta_hat),
            "psi_hat": list(self._log.psi_hat),
        }

    def _forces(self) -> dict[str, Any] | None:
        if self._log is None:
            return None
        log = self._log
        return {
            "sim_time_s": log.sim_time_s,
            "robots": {
                robot_id: {
                    "allocated_n": force,
                    "limit_n": limit,
                    "in_contact": contact,
                    "pushed_n": status.push_force_n if status is not None else None,
                }
                for robot_id, force, limit, contact in zip(
                    log.robots, log.force_n, log.force_limit_n, log.in_contact, strict=False
                )
                for status in (self._statuses.get(robot_id),)
            },
        }


def _friction_rgba(mu: float) -> tuple[float, float, float, float]:
    """Low friction pale blue (ice), high friction brown; mu 0.2 to 1.0 spans the scale."""
    t = min(max((mu - 0.2) / 0.8, 0.0), 1.0)
    return (0.55 + 0.1 * t, 0.75 - 0.35 * t, 0.90 - 0.70 * t, 0.6)


def _transform(stamp: Timestamp, child: str, translation: Vector3, rotation: Quaternion) -> FrameTransform:
    return FrameTransform(
        timestamp=stamp,
        parent_frame_id=WORLD_FRAME,
        child_frame_id=child,
        translation=translation,
        rotation=rotation,
    )
