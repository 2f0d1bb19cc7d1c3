"""Rotations as every stage uses them: quaternions (w first), matrices and the 6-D representation.

Quaternion and matrix conversions are scipy's (:class:`scipy.spatial.transform.Rotation`), wrapped
for the conventions here. All functions take batches: quaternions are ``(..., 4)`` arrays ``(w, x, y, z)``, rotation matrices
``(..., 3, 3)``. A rotation matrix ``R`` maps vectors from a child frame to its parent frame
(``v_parent = R @ v_child``), so its columns are the child's axes seen in the parent.

The 6-D representation (Zhou et al., CVPR 2019, as the seed paper uses it) is the first two columns
of the matrix, flattened as ``(a1x, a1y, a1z, a2x, a2y, a2z)``; :func:`sixd_to_matrix` maps any six
numbers back onto a rotation by Gram-Schmidt. The matrix/6-D functions only use indexing, arithmetic
and ``sqrt``, so they work on NumPy arrays and on torch tensors alike (the models use them too).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def _rotations(q: np.ndarray) -> tuple[Rotation, tuple[int, ...]]:
    """scipy Rotations of quaternions ``(..., 4)`` (w first), and the batch shape to restore."""
    q = np.asarray(q, dtype=float)
    return Rotation.from_quat(q.reshape(-1, 4), scalar_first=True), q.shape[:-1]


def quat_multiply(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Hamilton product ``q1 * q2`` of unit quaternions (apply ``q2`` first, then ``q1``); broadcasts."""
    a, b = np.broadcast_arrays(np.asarray(q1, dtype=float), np.asarray(q2, dtype=float))
    (first, shape), (second, _) = _rotations(a), _rotations(b)
    return (first * second).as_quat(scalar_first=True).reshape(*shape, 4)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate, the inverse of a unit quaternion."""
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Scale to unit length."""
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of quaternions ``(..., 4)`` (normalised first)."""
    rotations, shape = _rotations(q)
    return rotations.as_matrix().reshape(*shape, 3, 3)


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (w >= 0) of rotation matrices ``(..., 3, 3)``."""
    m = np.asarray(m, dtype=float)
    return Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat(canonical=True, scalar_first=True).reshape(*m.shape[:-2], 4)


def mean_quaternion(quats: np.ndarray) -> np.ndarray:
    """The mean orientation of quaternions ``(N, 4)`` (Markley's, as scipy computes it), w >= 0."""
    rotations, _ = _rotations(quats)
    return rotations.mean().as_quat(canonical=True, scalar_first=True)


def axis_angle_to_matrix(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about ``axis`` (``(..., 3)`` or ``(3,)``) by ``angle`` radians; broadcasts."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    rotvec = axis * np.asarray(angle, dtype=float)[..., None]
    return Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_matrix().reshape(*rotvec.shape[:-1], 3, 3)


def rot_x(angle: np.ndarray) -> np.ndarray:
    """Rotations about x by ``angle`` radians (any shape), ``(..., 3, 3)``."""
    return axis_angle_to_matrix(np.array([1.0, 0.0, 0.0]), angle)


def rot_y(angle: np.ndarray) -> np.ndarray:
    """Rotations about y by ``angle`` radians (any shape), ``(..., 3, 3)``."""
    return axis_angle_to_matrix(np.array([0.0, 1.0, 0.0]), angle)


def rot_z(angle: np.ndarray) -> np.ndarray:
    """Rotations about z by ``angle`` radians (any shape), ``(..., 3, 3)``."""
    return axis_angle_to_matrix(np.array([0.0, 0.0, 1.0]), angle)


def heading(m: np.ndarray, axis: int = 0) -> np.ndarray:
    """Heading (rotation about the vertical z axis) of the rotated ``axis`` (0: x, 1: y), radians.

    It is the direction of that axis projected onto the horizontal plane, from the parent's x
    towards its y: the body's facing direction for the device axis that pointed forward in a
    calibration hold (device y in the current app's level hold, device x with the arm stretched
    forward in the older releases').
    """
    m = np.asarray(m, dtype=float)
    return np.arctan2(m[..., 1, axis], m[..., 0, axis])


def matrix_to_sixd(m):
    """6-D representation ``(..., 6)``: the first two columns of ``(..., 3, 3)`` matrices."""
    first, second = m[..., :, 0], m[..., :, 1]
    return _concat(first, second)


def sixd_to_matrix(d):
    """Rotation matrices ``(..., 3, 3)`` from 6-D representations by Gram-Schmidt (the paper's f)."""
    a1, a2 = d[..., 0:3], d[..., 3:6]
    b1 = a1 / _norm(a1)
    b2 = a2 - (b1 * a2).sum(-1, keepdims=True) * b1
    b2 = b2 / _norm(b2)
    b3 = _cross(b1, b2)
    return _stack_columns(b1, b2, b3)


def _norm(v):
    return ((v * v).sum(-1, keepdims=True) + 1e-12) ** 0.5


def _cross(a, b):
    ax, ay, az = a[..., 0:1], a[..., 1:2], a[..., 2:3]
    bx, by, bz = b[..., 0:1], b[..., 1:2], b[..., 2:3]
    return _concat(ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)


def _concat(*parts):
    if isinstance(parts[0], np.ndarray):
        return np.concatenate(parts, axis=-1)
    import torch

    return torch.cat(parts, dim=-1)


def _stack_columns(*columns):
    if isinstance(columns[0], np.ndarray):
        return np.stack(columns, axis=-1)
    import torch

    return torch.stack(columns, dim=-1)
