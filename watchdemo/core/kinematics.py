"""Kinematics of the left arm in the body frame: joint angles, segment rotations, joint positions.

Frames (``docs/frames-and-files.md``): the body frame has its origin at the left shoulder, x forward, y left, z up.
Each arm segment has its own frame whose **x axis runs along the bone**, from the proximal joint to
the distal one; a segment's rotation maps its frame into the body frame. So

    elbow = R_upper[:, 0] * upper_len,    wrist = elbow + R_lower[:, 0] * lower_len.

The joint angles (all radians) of the virtual human's five degrees of freedom:

- ``azimuth``, ``elevation``: direction of the upper arm (0, 0 is straight forward; elevation -pi/2
  hangs the arm down; azimuth > 0 swings it out to the left),
- ``humeral``: rotation of the upper arm about its own axis (> 0 is internal rotation),
- ``flexion``: elbow flexion (0 is a straight arm),
- ``twist``: forearm pronation (> 0) or supination (< 0) about the forearm's own axis.

``R_upper = Rz(azimuth) Ry(-elevation) Rx(humeral)`` and
``R_lower = R_upper Ry(-flexion) Rx(twist)``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from watchdemo.core.rotations import rot_x, rot_y, rot_z

JOINT_NAMES = ("azimuth", "elevation", "humeral", "flexion", "twist")

#: Joint limits of a typical adult left arm, radians, in the order of :data:`JOINT_NAMES`.
JOINT_LIMITS = np.radians(
    np.array(
        [
            [-70.0, 130.0],  # azimuth: across the chest to the right ... out to the left and back
            [-90.0, 150.0],  # elevation: hanging down ... overhead
            [-60.0, 90.0],  # humeral rotation: external ... internal
            [0.0, 145.0],  # elbow flexion
            [-80.0, 100.0],  # forearm: supination ... pronation
        ]
    )
)


@dataclasses.dataclass(frozen=True)
class ArmRotations:
    """Segment rotations of an arm pose (or a batch of them), body frame."""

    upper: np.ndarray
    lower: np.ndarray


def joint_rotations(joints: np.ndarray) -> ArmRotations:
    """Segment rotations ``(..., 3, 3)`` of joint angles ``(..., 5)`` (see module docstring)."""
    azimuth, elevation, humeral, flexion, twist = np.moveaxis(np.asarray(joints, dtype=float), -1, 0)
    upper = rot_z(azimuth) @ rot_y(-elevation) @ rot_x(humeral)
    lower = upper @ rot_y(-flexion) @ rot_x(twist)
    return ArmRotations(upper=upper, lower=lower)


def arm_positions(upper, lower, upper_len, lower_len):
    """Elbow and wrist positions (body frame, metres) from segment rotations and arm lengths.

    Works on NumPy arrays and torch tensors: ``upper`` and ``lower`` are ``(..., 3, 3)``, the lengths
    scalars or arrays broadcastable to ``(...)``. Returns ``(elbow, wrist)``, each ``(..., 3)``.
    """
    upper_len = _as_last_axis(upper_len, upper)
    lower_len = _as_last_axis(lower_len, lower)
    elbow = upper[..., :, 0] * upper_len
    wrist = elbow + lower[..., :, 0] * lower_len
    return elbow, wrist


def _as_last_axis(length, like):
    if isinstance(length, (int, float)):
        return length
    return length[..., None] if getattr(length, "ndim", 0) > 0 else length


def _swivel_circle(wrist: np.ndarray, upper_len: float, lower_len: float):
    """Centre offset, radius and in-plane basis of the circle of elbow positions for ``wrist``."""
    distance = np.linalg.norm(wrist, axis=-1, keepdims=True)
    reach = 0.999 * (upper_len + lower_len)
    near = abs(upper_len - lower_len) + 1e-3
    clipped = np.clip(distance, near, reach)
    axis = wrist / np.maximum(distance, 1e-9)
    # Law of cosines: distance along the axis to the circle's centre, and its radius.
    along = (upper_len**2 - lower_len**2 + clipped**2) / (2 * clipped)
    radius = np.sqrt(np.maximum(upper_len**2 - along**2, 0.0))
    # "Down" perpendicular to the axis gives swivel 0; "out" (left) completes the circle's basis.
    down = np.array([0.0, 0.0, -1.0]) - (axis @ np.array([0.0, 0.0, -1.0]))[..., None] * axis
    fallback = np.array([0.0, 1.0, 0.0]) - axis[..., 1:2] * axis
    down = np.where(np.linalg.norm(down, axis=-1, keepdims=True) > 1e-6, down, fallback)
    down /= np.linalg.norm(down, axis=-1, keepdims=True)
    out = np.cross(axis, down)
    return along * axis, radius, down, out


def swivel_ik(
    wrist: np.ndarray, upper_len: float, lower_len: float, swivel: np.ndarray
) -> np.ndarray:
    """Elbow positions ``(..., 3)`` that put the wrist at ``wrist`` (body frame), by swivel angle.

    For a reachable wrist position the elbow lies on a circle about the shoulder-wrist axis; the
    swivel angle picks a point on it: 0 is the lowest elbow (the natural, relaxed choice), positive
    angles raise the elbow outwards (to the left, away from the body). Unreachable targets are pulled
    in to just inside the reach.
    """
    wrist = np.asarray(wrist, dtype=float)
    centre, radius, down, out = _swivel_circle(wrist, upper_len, lower_len)
    s = np.asarray(swivel, dtype=float)[..., None]
    return centre + radius * (np.cos(s) * down + np.sin(s) * out)


def elbow_circle(wrist: np.ndarray, upper_len: float, lower_len: float):
    """The circle of elbow positions that fit ``wrist``: ``(centre, radius, axis)``.

    ``centre`` ``(..., 3)`` and ``radius`` ``(..., 1)``; ``axis`` is the unit shoulder-to-wrist
    direction, the circle's normal.
    """
    wrist = np.asarray(wrist, dtype=float)
    centre, radius, _, _ = _swivel_circle(wrist, upper_len, lower_len)
    return centre, radius, wrist / np.maximum(np.linalg.norm(wrist, axis=-1, keepdims=True), 1e-9)


def swivel_angle(elbow: np.ndarray, wrist: np.ndarray, upper_len: float, lower_len: float) -> np.ndarray:
    """The swivel angle of an arm pose: the inverse of :func:`swivel_ik`."""
    wrist = np.asarray(wrist, dtype=float)
    centre, _, down, out = _swivel_circle(wrist, upper_len, lower_len)
    offset = np.asarray(elbow, dtype=float) - centre
    return np.arctan2((offset * out).sum(-1), (offset * down).sum(-1))


def segment_rotation(direction: np.ndarray, reference_up: np.ndarray) -> np.ndarray:
    """Rotation whose x axis is ``direction`` and whose z axis leans towards ``reference_up``.

    Builds a right-handed frame from a bone direction ``(..., 3)`` and a second vector that fixes the
    roll about the bone (it need not be perpendicular to it).
    """
    x = direction / np.linalg.norm(direction, axis=-1, keepdims=True)
    z = reference_up - (x * reference_up).sum(-1, keepdims=True) * x
    z /= np.linalg.norm(z, axis=-1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def joints_from_rotations(upper: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """Joint angles ``(..., 5)`` of segment rotations: the inverse of :func:`joint_rotations`.

    Exact away from the representation's singular poses (upper arm straight up or down, arm fully
    straight), where the split between the coupled angles is arbitrary but the rotations still match.
    """
    direction = upper[..., :, 0]
    azimuth = np.arctan2(direction[..., 1], direction[..., 0])
    elevation = np.arcsin(np.clip(direction[..., 2], -1.0, 1.0))
    base = rot_z(azimuth) @ rot_y(-elevation)
    roll = np.swapaxes(base, -1, -2) @ upper
    humeral = np.arctan2(roll[..., 2, 1], roll[..., 1, 1])
    elbow = np.swapaxes(upper, -1, -2) @ lower
    flexion = np.arctan2(elbow[..., 2, 0], elbow[..., 0, 0])
    twist = np.arctan2(-elbow[..., 1, 2], elbow[..., 1, 1])
    return np.stack([azimuth, elevation, humeral, flexion, twist], axis=-1)
