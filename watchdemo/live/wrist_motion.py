"""The wrist's own moves, from the watch's linear acceleration: what guiding the robot follows.

A person guiding the robot judges moves, not places: the held cube is 3 cm left of the square, so
the hand goes 3 cm right. The pose estimate places the wrist within about 6 cm, and that error
wanders: on twelve virtual people nobody tuned on (seeds 100-111, ``experiments/relative_moves.py``)
the shipped model's estimate of a guiding move of 6.6 cm errs by 7.4 cm, and a still arm's estimate
drifts 8.4 cm over a 3 s hold (up to 34), so every correction lands centimetres off. The watch
measures its moves better than it shows its place. Its linear acceleration, turned into the body
frame by the calibrated orientation and integrated twice from one moment of stillness to the next,
with the velocity's drift taken out so that the move ends at rest (a zero-velocity update, as
foot-mounted pedestrian navigation makes at every step), ends those moves 1.6 cm from the wrist's
true move (worst 4.8). Android computes linear acceleration as the accelerometer minus the gravity
of its gyro-driven fusion; were that gravity to lag the turn of the wrist, the error would grow
(the same moves: 1.7 cm with a 0.1 s lag, 2.5 cm with 0.2 s, 3.2 cm with 0.4 s; a real watch has
to say which).

Per datagram (:meth:`WristMotion.push`):

1. The acceleration in the body frame, ``a = O @ lacc`` (``O`` the calibrated orientation).
2. Stillness: gyro and linear acceleration, each averaged over the last :data:`STILL_S` seconds,
   below :data:`STILL_GYRO_RAD_S` and :data:`STILL_ACCEL_M_S2`.
3. Moving: ``v += a dt``, then ``p += v dt``.
4. At the first still datagram: the velocity left, ``v``, is drift that grew over the move's ``T``
   seconds; taken as having grown linearly, it moved ``p`` by ``v T / 2``, which is taken back,
   and ``v`` is set to zero. While still, ``p`` stays.
"""

from __future__ import annotations

import collections
from typing import NamedTuple

import numpy as np

from watchdemo.record.protocol import GYRO, IMU_INDEX, LACC

#: Seconds over which the wrist must be quiet to be still (a guiding hold lasts seconds).
STILL_S = 0.15
#: Gyro, averaged over :data:`STILL_S`, under which the wrist may be still, rad/s (a watch's bias is
#: about 0.02; a move turns the forearm most at its peak speed, where its acceleration crosses zero).
STILL_GYRO_RAD_S = 0.1
#: Linear acceleration, averaged over :data:`STILL_S`, under which the wrist may be still, m/s^2
#: (per datagram the noise is 0.05-0.2, too much to judge one datagram by). The three were chosen
#: in an ad-hoc sweep over the intervention's tuning seeds 3-8 (``experiments/relative_moves.py``'s
#: moves): at 0.1 rad/s, 0.1-0.25 s and 0.3-0.5 m/s^2 all end moves 1.4-1.6 cm off (0.15-0.2
#: rad/s: 1.5-2.3; the tighter 0.12-0.2 m/s^2: 1.8-2.8).
STILL_ACCEL_M_S2 = 0.3


class _Sample(NamedTuple):
    """One datagram in the stillness window."""

    dt: float
    gyro: np.ndarray
    lacc: np.ndarray
    acceleration: np.ndarray  # body frame


class WristMotion:
    """Integrates the watch's linear acceleration into a wrist displacement (see the module docstring).

    :attr:`displacement` is the wrist's move since the first datagram, body frame, metres; only
    differences of it mean anything.
    """

    def __init__(self) -> None:
        self.displacement = np.zeros(3)
        self.velocity = np.zeros(3)
        self.still = True
        self._moving_s = 0.0
        self._window: collections.deque[_Sample] = collections.deque()  # the last STILL_S seconds

    def push(self, fields: np.ndarray, orientation: np.ndarray) -> np.ndarray:
        """Take one datagram's fields (28) and its calibrated orientation ``(3, 3)``; return :attr:`displacement`."""
        dt = float(fields[IMU_INDEX["dt"]])
        if not 0.0 < dt < 1.0:  # the first datagram, or one after a gap: no interval to integrate over
            return self.displacement
        lacc = np.asarray(fields[LACC], dtype=float)
        self._window.append(_Sample(dt, np.asarray(fields[GYRO], dtype=float), lacc, orientation @ lacc))
        while sum(sample.dt for sample in self._window) - self._window[0].dt >= STILL_S:
            self._window.popleft()
        still = self._still()
        if still:
            if not self.still:  # the move just ended: take its velocity drift back out
                self.displacement = self.displacement - self.velocity * self._moving_s / 2.0
            self.velocity = np.zeros(3)
            self._moving_s = 0.0
        else:
            # A move starts before its window's mean shows it: begin with the datagrams in the window.
            for sample in self._window if self.still else [self._window[-1]]:
                self.velocity = self.velocity + sample.acceleration * sample.dt
                self.displacement = self.displacement + self.velocity * sample.dt
                self._moving_s += sample.dt
        self.still = still
        return self.displacement

    def _still(self) -> bool:
        """Whether the window spans :data:`STILL_S` and its time-weighted gyro and acceleration are quiet."""
        steps = np.array([sample.dt for sample in self._window])
        if steps.sum() < STILL_S:
            return False
        gyro = steps @ np.array([sample.gyro for sample in self._window]) / steps.sum()
        lacc = steps @ np.array([sample.lacc for sample in self._window]) / steps.sum()
        return bool(np.linalg.norm(gyro) < STILL_GYRO_RAD_S and np.linalg.norm(lacc) < STILL_ACCEL_M_S2)
