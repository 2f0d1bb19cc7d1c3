"""Model inputs from watch datagrams: the seed authors' 20 features, plus the subject's arm lengths.

Per datagram, in the authors' order: ``dt``, gyro (3), integrated linear acceleration ``lvel`` (3),
mean linear acceleration ``lacc`` (3), gravity (3), the calibrated watch orientation in 6-D (6) and
relative pressure. The paper's models also take the arm lengths (Section III-C); they are the two
last columns here, and a model says in its config whether it uses them.

Models see windows of consecutive rows (:func:`window_indices`); the first rows of a recording,
which have fewer predecessors, repeat the first row, in training and at inference alike.
Standardisation statistics (:func:`feature_statistics`) are stored inside each model.
"""

from __future__ import annotations

import numpy as np

from watchdemo.core.rotations import matrix_to_sixd
from watchdemo.pose.calibration import Calibration
from watchdemo.record.protocol import GRAV, IMU_INDEX, ROTVEC

WATCH_FEATURES: tuple[str, ...] = (
    "dt",
    *(f"gyro_{a}" for a in "xyz"),
    *(f"lvel_{a}" for a in "xyz"),
    *(f"lacc_{a}" for a in "xyz"),
    *(f"grav_{a}" for a in "xyz"),
    *(f"rot6d_{i}" for i in range(1, 7)),
    "rel_pressure",
)
ARM_FEATURES: tuple[str, ...] = ("upper_arm_m", "lower_arm_m")

_IMU_BLOCK = slice(IMU_INDEX["gyro_x"], IMU_INDEX["lacc_z"] + 1)  # gyro, lvel, lacc: contiguous


def feature_block(prefix: str) -> slice:
    """Columns of one quantity in :data:`WATCH_FEATURES`: ``"gyro"``, ``"lvel"``, ``"lacc"``,
    ``"grav"`` (3 each) or ``"rot6d"`` (6)."""
    columns = [i for i, name in enumerate(WATCH_FEATURES) if name.startswith(prefix + "_")]
    if not columns:
        raise ValueError(f"no feature block {prefix!r}")
    return slice(columns[0], columns[-1] + 1)


def feature_names(with_arm_lengths: bool) -> tuple[str, ...]:
    """Names of the feature columns a model with or without arm-length inputs sees."""
    return WATCH_FEATURES + (ARM_FEATURES if with_arm_lengths else ())


def watch_features(fields: np.ndarray, calibration: Calibration) -> np.ndarray:
    """The 20 watch features ``(N, 20)`` float32 of datagrams ``(N, 28)``."""
    fields = np.asarray(fields, dtype=float)
    orientation = calibration.orientation(fields[:, ROTVEC])
    return np.concatenate(
        [
            fields[:, IMU_INDEX["dt"], None],
            fields[:, _IMU_BLOCK],
            fields[:, GRAV],
            matrix_to_sixd(orientation),
            calibration.relative_pressure(fields[:, IMU_INDEX["pressure"]])[:, None],
        ],
        axis=1,
    ).astype(np.float32)


def session_features(
    fields: np.ndarray,
    calibration: Calibration,
    upper_arm_m: float,
    lower_arm_m: float,
    with_arm_lengths: bool = True,
) -> np.ndarray:
    """All feature columns of a recording, ``(N, 20)`` or ``(N, 22)`` float32."""
    features = watch_features(fields, calibration)
    if not with_arm_lengths:
        return features
    lengths = np.broadcast_to(np.float32([upper_arm_m, lower_arm_m]), (len(features), 2))
    return np.concatenate([features, lengths], axis=1)


def window_indices(ends: np.ndarray, sequence_start: np.ndarray, window: int) -> np.ndarray:
    """Row indices ``(B, window)`` of the windows ending at rows ``ends``.

    ``sequence_start[i]`` is the first row of the recording that row ``i`` belongs to; windows never
    reach across it (earlier positions repeat the recording's first row).
    """
    ends = np.asarray(ends)
    offsets = np.arange(1 - window, 1)
    return np.maximum(ends[:, None] + offsets, np.asarray(sequence_start)[ends][:, None])


def sliding_windows(features: np.ndarray, window: int) -> np.ndarray:
    """Every row's window ``(N, window, F)`` of one recording's features ``(N, F)``."""
    n = len(features)
    return features[window_indices(np.arange(n), np.zeros(n, dtype=int), window)]


def feature_statistics(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation per column, float32; constant columns get a std of 1."""
    features = np.asarray(features, dtype=np.float64)
    mean = features.mean(axis=0)
    std = features.std(axis=0)
    std = np.where(std < 1e-6, 1.0, std)
    return mean.astype(np.float32), std.astype(np.float32)
