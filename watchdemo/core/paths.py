"""Paths in space: the minimum-jerk profile and arc-length resampling, for every stage that moves a point.

The virtual person's reaches, the blend that anchors a demo's ends and the DTW distance between
paths all use these; one home keeps them the same.
"""

from __future__ import annotations

import numpy as np


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk progress ``10 s^3 - 15 s^4 + 6 s^5`` at phases ``s`` in [0, 1] (Flash & Hogan 1985).

    It starts and ends at rest with zero acceleration, the classic profile of human reaching.
    """
    s = np.asarray(s, dtype=float)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def cumulative_length(path: np.ndarray) -> np.ndarray:
    """Arc length from the start of ``path`` ``(N, D)`` to each of its points, ``(N,)``."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])


def along_length(path: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Points at ``fractions`` (0: start, 1: end) of ``path``'s arc length, linearly interpolated."""
    path = np.asarray(path, dtype=float)
    along = cumulative_length(path)
    if along[-1] < 1e-12:
        return np.repeat(path[-1:], len(fractions), axis=0)
    ticks = np.asarray(fractions, dtype=float) * along[-1]
    return np.column_stack([np.interp(ticks, along, path[:, k]) for k in range(path.shape[1])])


def resample_by_length(path: np.ndarray, points: int) -> np.ndarray:
    """``points`` positions evenly spaced along ``path``'s arc length (its ends included)."""
    return along_length(path, np.linspace(0.0, 1.0, points))
