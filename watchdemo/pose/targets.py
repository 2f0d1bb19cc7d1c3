"""The four prediction targets the seed paper compares, and arm positions decoded from each.

- ``sixd`` (default): upper- and lower-arm rotations in the 6-D representation (12 values).
- ``quat``: the same rotations as unit quaternions with ``w >= 0`` (8 values).
- ``xyz``: elbow and wrist positions, body frame, metres (6 values).
- ``polar``: directions of the upper and lower arm as azimuth and elevation angles (4 values).

Rotation and polar targets give positions by forward kinematics with the subject's arm lengths, so
predictions always respect them; ``xyz`` predictions need not.
"""

from __future__ import annotations

import numpy as np

from watchdemo.core.kinematics import arm_positions
from watchdemo.core.rotations import (
    matrix_to_quat,
    matrix_to_sixd,
    quat_to_matrix,
)

TARGET_SIZES: dict[str, int] = {"sixd": 12, "quat": 8, "xyz": 6, "polar": 4}
TARGETS: tuple[str, ...] = tuple(TARGET_SIZES)


def check_target(target: str) -> str:
    """Return ``target`` if it is known, else raise ValueError naming the choices."""
    if target not in TARGET_SIZES:
        raise ValueError(f"unknown target {target!r}; choose one of {', '.join(TARGETS)}")
    return target


def encode_targets(target: str, upper: np.ndarray, lower: np.ndarray, upper_len, lower_len) -> np.ndarray:
    """Target values ``(N, size)`` float32 of segment rotations ``(N, 3, 3)`` and arm lengths."""
    check_target(target)
    if target == "sixd":
        values = np.concatenate([matrix_to_sixd(upper), matrix_to_sixd(lower)], axis=-1)
    elif target == "quat":
        values = np.concatenate([matrix_to_quat(upper), matrix_to_quat(lower)], axis=-1)
    elif target == "xyz":
        elbow, wrist = arm_positions(upper, lower, np.asarray(upper_len), np.asarray(lower_len))
        values = np.concatenate([elbow, wrist], axis=-1)
    else:
        values = np.concatenate([_polar(upper[..., :, 0]), _polar(lower[..., :, 0])], axis=-1)
    return values.astype(np.float32)


def decode_positions(target: str, values: np.ndarray, upper_len, lower_len) -> tuple[np.ndarray, np.ndarray]:
    """Elbow and wrist ``(..., 3)`` from target values ``(..., size)``; lengths broadcast to ``(...)``."""
    check_target(target)
    values = np.asarray(values, dtype=np.float64)
    upper_len = np.asarray(upper_len, dtype=np.float64)[..., None]
    lower_len = np.asarray(lower_len, dtype=np.float64)[..., None]
    if target == "xyz":
        return values[..., 0:3], values[..., 3:6]
    if target == "polar":
        upper_dir, lower_dir = _direction(values[..., 0:2]), _direction(values[..., 2:4])
    elif target == "sixd":  # a bone's direction is its rotation's first column, which Gram-Schmidt only normalises
        upper_dir, lower_dir = _unit(values[..., 0:3]), _unit(values[..., 6:9])
    else:
        upper_dir, lower_dir = quat_to_matrix(values[..., 0:4])[..., :, 0], quat_to_matrix(values[..., 4:8])[..., :, 0]
    elbow = upper_dir * upper_len
    return elbow, elbow + lower_dir * lower_len


def _unit(vectors: np.ndarray) -> np.ndarray:
    return vectors / np.sqrt((vectors * vectors).sum(axis=-1, keepdims=True) + 1e-12)


def _polar(direction: np.ndarray) -> np.ndarray:
    """Azimuth about z from x, and elevation above the horizontal, of unit vectors ``(..., 3)``."""
    x, y, z = np.moveaxis(direction, -1, 0)
    return np.stack([np.arctan2(y, x), np.arctan2(z, np.hypot(x, y))], axis=-1)


def _direction(angles: np.ndarray) -> np.ndarray:
    azimuth, elevation = angles[..., 0], angles[..., 1]
    return np.stack(
        [np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)], axis=-1
    )
