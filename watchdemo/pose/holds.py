"""When the watch is held still: the one detector of still holds, with the test as a parameter.

Two stages look for holds: calibration for the older releases' 3-second holds, and segmentation for
the rests between placements. They differ in how still and how long, not in how stillness is judged:
the size of the angular velocity (and of the linear acceleration, where asked), averaged over a short
window so that a single noisy datagram neither breaks a hold nor makes one.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.ndimage import uniform_filter1d

from watchdemo.record.protocol import GYRO, LACC


@dataclasses.dataclass(frozen=True)
class Stillness:
    """What counts as a still hold.

    Attributes:
        window_s: the window over which the sizes are averaged.
        gyro_max: the averaged angular speed (rad/s) below which the watch is still.
        lacc_max: the averaged linear acceleration (m/s^2) below which it is still (None: not judged).
        min_hold_s: the shortest hold that counts.
        merge_gap_s: still stretches this close together count as one hold (a twitch does not split it).
    """

    window_s: float
    gyro_max: float
    min_hold_s: float
    lacc_max: float | None = None
    merge_gap_s: float = 0.0


def still_mask(fields: np.ndarray, times_s: np.ndarray, test: Stillness) -> np.ndarray:
    """``(N,)`` bool: the watch is still at each datagram, by ``test``'s window means."""
    fields = np.asarray(fields, dtype=np.float64)
    step = max(float(np.median(np.diff(times_s))), 1e-3) if len(times_s) > 1 else 1.0
    width = max(int(round(test.window_s / step)), 1)
    still = uniform_filter1d(np.linalg.norm(fields[:, GYRO], axis=1), width, mode="nearest") < test.gyro_max
    if test.lacc_max is not None:
        still &= uniform_filter1d(np.linalg.norm(fields[:, LACC], axis=1), width, mode="nearest") < test.lacc_max
    return still


def still_holds(fields: np.ndarray, times_s: np.ndarray, test: Stillness) -> list[tuple[int, int]]:
    """Row ranges ``[start, stop)`` of the holds ``test`` finds, in time order."""
    times_s = np.asarray(times_s, dtype=float)
    still = np.concatenate([[False], still_mask(fields, times_s, test), [False]])
    edges = np.flatnonzero(np.diff(still.astype(np.int8)))
    stretches: list[list[int]] = []
    for start, stop in zip(edges[::2], edges[1::2]):
        if stretches and times_s[start] - times_s[stretches[-1][1] - 1] < test.merge_gap_s:
            stretches[-1][1] = int(stop)
        else:
            stretches.append([int(start), int(stop)])
    return [(a, b) for a, b in stretches if times_s[b - 1] - times_s[a] >= test.min_hold_s]
