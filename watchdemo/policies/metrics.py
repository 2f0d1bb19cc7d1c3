"""Path measures of one placement: length, jerk, and how human-like it is (DTW to a human's path)."""

from __future__ import annotations

import numpy as np

from watchdemo.core.paths import resample_by_length

#: Points each path is resampled to (evenly by arc length) before DTW, so speed does not count.
DTW_POINTS = 50


def path_length(path: np.ndarray) -> float:
    """Length (m) of a ``(T, 3)`` path."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def mean_jerk(path: np.ndarray, dt: float) -> float:
    """Mean magnitude (m/s^3) of the third time derivative of a path sampled every ``dt`` seconds."""
    if len(path) < 4:
        return 0.0
    return float(np.linalg.norm(np.diff(path, n=3, axis=0), axis=1).mean() / dt**3)


def dtw_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Dynamic-time-warping distance of two paths: mean distance (m) between matched points.

    Both paths are first resampled by arc length (:func:`resample_by_length`), so the measure
    compares shapes, not speeds. The cost is the optimal warping's summed point distances divided
    by the number of matched pairs on it. The table is filled one anti-diagonal at a time (each
    cell needs only the two diagonals before it), so evaluating hundreds of goals stays quick.
    """
    a, b = resample_by_length(np.asarray(a, float), DTW_POINTS), resample_by_length(np.asarray(b, float), DTW_POINTS)
    cost = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    n, m = cost.shape
    total = np.full((n + 1, m + 1), np.inf)
    steps = np.zeros((n + 1, m + 1))
    total[0, 0] = 0.0
    for diagonal in range(2, n + m + 1):
        i = np.arange(max(1, diagonal - m), min(n, diagonal - 1) + 1)
        j = diagonal - i
        options = np.stack([total[i - 1, j - 1], total[i - 1, j], total[i, j - 1]])
        k = options.argmin(axis=0)  # ties go to the diagonal move first, then i - 1
        total[i, j] = cost[i - 1, j - 1] + options[k, np.arange(len(i))]
        steps[i, j] = steps[i - (k != 2), j - (k != 1)] + 1
    return float(total[n, m] / steps[n, m])
