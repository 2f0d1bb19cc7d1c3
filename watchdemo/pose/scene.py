"""Foxglove messages that show the estimated arm: a ``SceneUpdate`` per pose, a body-frame transform.

The arm is drawn in the ``body`` frame (origin at the left shoulder, x forward, y left, z up): a
line from shoulder to elbow to wrist, a sphere at each joint, and a translucent ellipsoid at the
wrist and elbow whose size is twice the MC-dropout standard deviation per axis. The arm turns red
while the wrist samples are multimodal. A ``FrameTransform`` places the body frame in the env
``world`` frame (the session's placement), so Foxglove can show the arm next to the robot.
"""

from __future__ import annotations

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp

from watchdemo.core.placement import Placement

BODY_FRAME = "body"
WORLD_FRAME = "world"
_ARM = Color(r=0.15, g=0.55, b=0.95, a=1.0)
_AMBIGUOUS = Color(r=0.95, g=0.25, b=0.2, a=1.0)
_JOINT_SIZE = 0.035


def timestamp(t_ns: int) -> Timestamp:
    """A protobuf timestamp of a time in nanoseconds."""
    return Timestamp(seconds=int(t_ns) // 1_000_000_000, nanos=int(t_ns) % 1_000_000_000)


def arm_scene(
    t_ns: int,
    elbow: np.ndarray,
    wrist: np.ndarray,
    elbow_std: np.ndarray,
    wrist_std: np.ndarray,
    multimodal: bool = False,
) -> SceneUpdate:
    """One ``SceneUpdate`` of the arm at time ``t_ns`` (positions in the body frame, metres)."""
    color = _AMBIGUOUS if multimodal else _ARM
    points = [np.zeros(3), np.asarray(elbow), np.asarray(wrist)]
    spheres = [sphere(p, np.full(3, _JOINT_SIZE), color) for p in points]
    for centre, std in ((elbow, elbow_std), (wrist, wrist_std)):
        spread = Color(r=color.r, g=color.g, b=color.b, a=0.25)
        spheres.append(sphere(centre, np.maximum(2 * np.asarray(std), 0.005), spread))
    line = LinePrimitive(
        type=LinePrimitive.LINE_STRIP,
        pose=Pose(orientation=Quaternion(w=1.0)),
        thickness=0.02,
        points=[point(p) for p in points],
        color=color,
    )
    entity = SceneEntity(
        timestamp=timestamp(t_ns), frame_id=BODY_FRAME, id="left_arm", frame_locked=True, spheres=spheres, lines=[line]
    )
    return SceneUpdate(entities=[entity])


def body_transform(t_ns: int, placement: Placement) -> FrameTransform:
    """Where the body frame sits in the env world frame (the session's placement)."""
    half = placement.facing_rad / 2
    origin = np.add(placement.shoulder, placement.offset)
    return FrameTransform(
        timestamp=timestamp(t_ns),
        parent_frame_id=WORLD_FRAME,
        child_frame_id=BODY_FRAME,
        translation=Vector3(x=origin[0], y=origin[1], z=origin[2]),
        rotation=Quaternion(w=float(np.cos(half)), x=0.0, y=0.0, z=float(np.sin(half))),
    )


def point(p: np.ndarray) -> Point3:
    """A Foxglove point of a position (metres)."""
    return Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def sphere(centre: np.ndarray, size: np.ndarray, color: Color) -> SpherePrimitive:
    """A Foxglove sphere (an ellipsoid of diameters ``size``) at ``centre``, unrotated."""
    return SpherePrimitive(
        pose=Pose(position=Vector3(x=float(centre[0]), y=float(centre[1]), z=float(centre[2])), orientation=Quaternion(w=1.0)),
        size=Vector3(x=float(size[0]), y=float(size[1]), z=float(size[2])),
        color=color,
    )
