"""Model inputs from watch datagrams: the seed authors' 20 features, plus the subject's arm lengths.

Per datagram, in the authors' order: ``dt``, gyro (3), integrated linear acceleration ``lvel`` (3),
mean linear acceleration ``lacc`` (3), gravity (3), the calibrated watch orientation in 6-D (6) and
relative pressure. The paper's models also take the arm lengths (Section III-C); they are the two
last columns here, and a model says in its config whether it uses them.

A model may also take inputs derived from consecutive rows (:func:`elbow_acceleration`); it
computes them itself from these columns (:meth:`watchdemo.pose.models.PoseModelConfig.inputs`).

Models see windows of consecutive rows (:func:`window_indices`); the first rows of a recording,
which have fewer predecessors, repeat the first row, in training and at inference alike.
Standardisation statistics (:func:`feature_statistics`) are stored inside each model.
"""

from __future__ import annotations

import numpy as np

from watchdemo.core.rotations import matrix_to_sixd, sixd_to_matrix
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
#: Derived inputs a model may add after those (:func:`elbow_acceleration`).
ELBOW_FEATURES: tuple[str, ...] = tuple(f"elbow_acc_{a}" for a in "xyz")
#: Datagrams back over which the gyro's change gives the forearm's angular acceleration (causal;
#: about 36 ms at the app's rate, which keeps the rate's noise below the signal).
ANGULAR_ACCELERATION_LAG = 3
#: Where the watch sits on the forearm, back from the wrist (metres; the virtual people's 2-5 cm).
WATCH_BACK_FROM_WRIST_M = 0.035
#: Rows whose derived inputs are computed at once: their float64 temporaries (a rotation matrix per
#: row among them) would take gigabytes for a whole training set.
DERIVED_CHUNK_ROWS = 250_000

_IMU_BLOCK = slice(IMU_INDEX["gyro_x"], IMU_INDEX["lacc_z"] + 1)  # gyro, lvel, lacc: contiguous


def feature_block(prefix: str) -> slice:
    """Columns of one quantity in :data:`WATCH_FEATURES`: ``"gyro"``, ``"lvel"``, ``"lacc"``,
    ``"grav"`` (3 each) or ``"rot6d"`` (6)."""
    columns = [i for i, name in enumerate(WATCH_FEATURES) if name.startswith(prefix + "_")]
    if not columns:
        raise ValueError(f"no feature block {prefix!r}")
    return slice(columns[0], columns[-1] + 1)


_DT = WATCH_FEATURES.index("dt")
_GYRO, _LACC, _ROT6D = (feature_block(name) for name in ("gyro", "lacc", "rot6d"))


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


def elbow_acceleration(features: np.ndarray, sequence_start: np.ndarray, lower_arm_m) -> np.ndarray:
    """The elbow's linear acceleration in the calibrated body frame, ``(N, 3)`` float32, from the watch.

    The watch rides on the forearm, so its acceleration is the elbow's plus the forearm's rotation
    about the elbow: ``a_watch = a_elbow + alpha x l + omega x (omega x l)``, with ``l`` the elbow to the
    watch along the device's x axis (the forearm's length less :data:`WATCH_BACK_FROM_WRIST_M`),
    ``omega`` the gyro and ``alpha`` its change over :data:`ANGULAR_ACCELERATION_LAG` datagrams. What
    is left of ``lacc`` is how the upper arm swings the elbow about the shoulder, which tells where
    the elbow is. A network given ``lacc``, the gyro and the orientation could compute it, yet given
    it as well does better: with these three inputs more, a 128-unit LSTM on 150 virtual people is 9-18%
    closer in the motion styles it trained on (demos: 3-11%) and 9-16% closer in one it did not
    (``experiments/results/loso_elbow_acceleration.md``). Rows are consecutive datagrams of the
    recordings that ``sequence_start`` marks (as in :class:`~watchdemo.pose.dataset.PoseDataset`); the
    first rows of each look back only to its start. ``lower_arm_m`` is a scalar or one per row.
    """
    sequence_start = np.asarray(sequence_start)
    lower_arm_m = np.broadcast_to(np.asarray(lower_arm_m, dtype=np.float64), (len(features),))
    out = np.empty((len(features), 3), dtype=np.float32)
    for start in range(0, len(features), DERIVED_CHUNK_ROWS):  # float64 temporaries of a chunk at a time
        stop, first = start + DERIVED_CHUNK_ROWS, max(start - ANGULAR_ACCELERATION_LAG, 0)
        starts = np.maximum(sequence_start[first:stop] - first, 0)
        out[start:stop] = _elbow_acceleration(features[first:stop], starts, lower_arm_m[first:stop])[start - first :]
    return out


def latest_elbow_acceleration(recent: np.ndarray, lower_arm_m: float) -> np.ndarray:
    """:func:`elbow_acceleration` at the last of ``recent``, ``(3,)`` float32: what a live stream
    computes per datagram. ``recent`` are the last rows of one recording, up to
    :data:`ANGULAR_ACCELERATION_LAG` + 1 of them (fewer at its start); the rows before the last
    are not redone (a streamed datagram's inputs in 100 us against 160, timed side by side)."""
    recent = np.asarray(recent, dtype=np.float64)
    span = recent[1:, _DT].sum(keepdims=True)[None]
    return _about_elbow(recent[-1:], recent[:1, _GYRO], span, np.array([float(lower_arm_m)]))[0].astype(np.float32)


def _elbow_acceleration(features: np.ndarray, sequence_start: np.ndarray, lower_arm_m: np.ndarray) -> np.ndarray:
    """:func:`elbow_acceleration` of rows few enough to work on in float64 at once."""
    f = np.asarray(features, dtype=np.float64)
    rows = np.arange(len(f))
    back = np.maximum(rows - ANGULAR_ACCELERATION_LAG, sequence_start)
    elapsed = np.cumsum(f[:, _DT])
    span = (elapsed - elapsed[back])[:, None]
    return _about_elbow(f, f[back, _GYRO], span, lower_arm_m)


def _about_elbow(f: np.ndarray, gyro_before: np.ndarray, span: np.ndarray, lower_arm_m: np.ndarray) -> np.ndarray:
    """The elbow's acceleration, body frame ``(N, 3)``, at float64 rows ``f``, given the gyro
    :data:`ANGULAR_ACCELERATION_LAG` rows back and the seconds ``span`` ``(N, 1)`` since."""
    gyro = f[:, _GYRO]
    alpha = np.divide(gyro - gyro_before, span, out=np.zeros_like(gyro), where=span > 1e-4)
    lever = lower_arm_m[:, None] - WATCH_BACK_FROM_WRIST_M
    # With l = lever * x: alpha x l = lever (0, alpha_z, -alpha_y) and omega x (omega x l) =
    # lever (omega_x omega - |omega|^2 x), written out (np.cross costs a streamed datagram 20 us a call).
    about_elbow = gyro[:, :1] * gyro
    about_elbow[:, 0] -= (gyro**2).sum(axis=1)
    about_elbow[:, 1] += alpha[:, 2]
    about_elbow[:, 2] -= alpha[:, 1]
    elbow_in_device = f[:, _LACC] - lever * about_elbow
    orientation = sixd_to_matrix(f[:, _ROT6D])
    return np.einsum("nij,nj->ni", orientation, elbow_in_device)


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
