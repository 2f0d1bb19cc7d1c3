"""Does the estimated wrist move as the watch says it moves? Inputs for the spread's difficulty model.

The watch measures its own velocity changes well: each datagram's ``lvel`` is its linear
acceleration integrated over the interval (``live/wrist_motion.py`` dead-reckons guiding moves from
it within 1.6 cm). An arm estimate with the elbow in the wrong place moves its wrist differently
from the watch: it speeds up where the watch did not, or stays put while the watch moved. How far
the two disagree is evidence of how wrong the estimate is, which the estimate's own spread does not
see. On the calibration subjects of a 128-unit model shipped before (validation subjects the difficulty
model was not fitted on) these features raise its correlation with the wrist error from 0.455 to 0.493, and from
0.496 to 0.517 beside the LSTM's state (``experiments/calibrate_spread.py`` records how).

Per datagram and for each window of :data:`WINDOWS` datagrams (0.1, 0.25 and 0.75 s at the app's
80 Hz), three velocity changes over the window, as logarithms of their norms:

1. *measured*: the sum of ``lvel`` turned into the body frame by the calibrated orientation;
2. *estimated*: the change of the estimated wrist's velocity (finite differences);
3. *residual*: measured minus estimated.

Both velocities are smoothed by the same exponential filter (:data:`VELOCITY_SMOOTHING`), so that
neither lags the other: on the true wrist of virtual people the residual is then a fifth of the
measured change where the watch moves, against a third to a half with only the estimate smoothed,
and an arm turned 40 degrees about the shoulder shows 3.0-3.6 times the truth's residual, against
1.6-2.1 times (three 20 s sessions, an ad-hoc check; ``tests/test_motion_check.py`` holds one).

Each also averaged over the last :data:`AVERAGES` datagrams (exponential moving averages), so the
model sees whether the disagreement persists. Everything is causal and carried in a
:class:`MotionState`, so a stream fed one datagram at a time gets exactly the features of one pass
over the whole recording (:func:`motion_features`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.signal import lfilter

from watchdemo.core.rotations import sixd_to_matrix
from watchdemo.pose.features import WATCH_FEATURES, feature_block

#: Windows (datagrams) over which velocity changes are compared.
WINDOWS: tuple[int, ...] = (8, 20, 60)
#: Time constants (datagrams) of the moving averages of each comparison.
AVERAGES: tuple[int, ...] = (40, 400)
#: Weight of the newest finite-difference velocity in the smoothed wrist velocity.
VELOCITY_SMOOTHING = 0.2
#: Added to norms (m/s) before their logarithm: a still arm's changes are noise below this.
LOG_OFFSET_MS = 1e-3
#: Shortest interval (s) a finite difference divides by (a repeated timestamp would give infinity).
MIN_DT_S = 1e-3

_COMPARISONS = ("residual", "measured", "estimated")
_BASE = tuple(f"log_{name}_dv_{window}" for window in WINDOWS for name in _COMPARISONS)
#: Names of the columns :func:`motion_features` returns, in order.
MOTION_FEATURES: tuple[str, ...] = _BASE + tuple(f"{name}_avg_{tau}" for tau in AVERAGES for name in _BASE)

_DT = WATCH_FEATURES.index("dt")
_LVEL, _ROT6D = feature_block("lvel"), feature_block("rot6d")


@dataclasses.dataclass(frozen=True)
class MotionState:
    """What :func:`motion_features` carries from one call to the next within a recording."""

    wrist: np.ndarray  #: (3,) the last estimated wrist position
    measured: np.ndarray  #: (3,) the watch's velocity change since the recording began
    velocities: np.ndarray  #: (max(WINDOWS), 2, 3) the last smoothed (estimated, measured) velocities
    averages: np.ndarray  #: (len(AVERAGES), len(_BASE)) the moving averages' last values


def motion_features(
    wrist: np.ndarray, inputs: np.ndarray, state: MotionState | None = None
) -> tuple[np.ndarray, MotionState]:
    """Features ``(N, len(MOTION_FEATURES))`` of ``N`` consecutive datagrams of one recording.

    ``wrist`` ``(N, 3)`` is the estimated wrist (body frame, metres), ``inputs`` the model's feature
    rows ``(N, >= 20)``. Without ``state`` the recording starts here, at rest (before its first
    datagram nothing moved); pass the returned state to continue.
    """
    wrist = np.asarray(wrist, dtype=np.float64)
    inputs = np.asarray(inputs, dtype=np.float64)
    orientation = sixd_to_matrix(inputs[:, _ROT6D])
    measured_step = np.einsum("nij,nj->ni", orientation, inputs[:, _LVEL])
    history = max(WINDOWS)
    fresh = state is None
    if fresh:  # the first datagram has nothing to have moved from: no velocity, no change
        measured_step[0] = 0.0
        state = MotionState(wrist[0], np.zeros(3), np.zeros((history, 2, 3)), np.zeros((len(AVERAGES), len(_BASE))))
    # 1. The estimated wrist's velocity and the watch's measured one (up to its unknown start),
    #    smoothed alike so that neither lags the other.
    previous = np.concatenate([state.wrist[None], wrist[:-1]])
    estimated = (wrist - previous) / np.maximum(inputs[:, _DT, None], MIN_DT_S)
    measured = state.measured + np.cumsum(measured_step, axis=0)
    smoothed = _moving_average(np.stack([estimated, measured], axis=1), VELOCITY_SMOOTHING, state.velocities[-1])
    # 2. Velocity changes over each window (residual, measured, estimated), and their logarithms.
    velocities = np.concatenate([state.velocities, smoothed])
    now = velocities[history:]
    changes = []
    for window in WINDOWS:
        change = now - velocities[history - window : len(velocities) - window]
        changes += [change[:, 1] - change[:, 0], change[:, 1], change[:, 0]]
    base = np.log(np.sqrt((np.stack(changes, axis=1) ** 2).sum(axis=2)) + LOG_OFFSET_MS)
    # 3. Their moving averages.
    last = np.tile(base[0], (len(AVERAGES), 1)) if fresh else state.averages  # averages start at the first value
    averaged = [_moving_average(base, 1.0 / tau, last[k]) for k, tau in enumerate(AVERAGES)]
    after = MotionState(
        wrist=wrist[-1],
        measured=measured[-1],
        velocities=velocities[-history:],
        averages=np.stack([avg[-1] for avg in averaged]),
    )
    return np.concatenate([base, *averaged], axis=1), after


def _moving_average(values: np.ndarray, weight: float, last: np.ndarray) -> np.ndarray:
    """Exponential moving average along the first axis, ``y = last + weight * (x - last)`` row by row."""
    if len(values) == 1:  # one streamed datagram: cheaper than setting up a filter
        return last[None] + weight * (values - last[None])
    return lfilter([weight], [1.0, weight - 1.0], values, axis=0, zi=((1.0 - weight) * last)[None])[0]


def recording_motion_features(wrist: np.ndarray, inputs: np.ndarray, sequence_start: np.ndarray) -> np.ndarray:
    """:func:`motion_features` of rows that may span several recordings (``sequence_start`` as in
    :class:`~watchdemo.pose.dataset.PoseDataset`), each recording from its own start."""
    out = np.empty((len(wrist), len(MOTION_FEATURES)))
    starts = np.flatnonzero(np.asarray(sequence_start) == np.arange(len(wrist)))
    for start, stop in zip(starts, list(starts[1:]) + [len(wrist)]):
        out[start:stop] = motion_features(wrist[start:stop], inputs[start:stop])[0]
    return out
