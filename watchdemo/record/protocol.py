"""The smartwatch app's UDP wire format: decode, encode and validate its datagrams.

Two streams (see ``docs/watch-protocol.md``):

- IMU: one 112-byte datagram per sample, 28 big-endian float32 values, to port 46000.
- Audio: 2048-byte datagrams of mono 16-bit little-endian PCM at 44,000 Hz, to port 65001.

Neither has a header or sequence number, so the receiver's only defence against garbage is
:func:`validate_imu`, which names the reason a datagram must be rejected.
"""

from __future__ import annotations

import math
import struct
from typing import NamedTuple, Sequence

import numpy as np

#: The 28 IMU fields in wire order, each with its unit and meaning.
IMU_FIELD_DOCS: tuple[tuple[str, str], ...] = (
    ("dt", "seconds since the previous message, measured on the watch (at most 1.0)"),
    ("hour", "watch wall-clock hour, local time, 0..23"),
    ("minute", "watch wall-clock minute, 0..59"),
    ("second", "watch wall-clock second, 0..59"),
    ("nano", "nanoseconds within that second (float32, about 7 significant digits)"),
    ("rotvec_w", "rotation vector: device-to-ENU unit quaternion, w"),
    ("rotvec_x", "rotation vector quaternion, x"),
    ("rotvec_y", "rotation vector quaternion, y"),
    ("rotvec_z", "rotation vector quaternion, z"),
    ("rotvec_conf", "heading accuracy estimate, radians (0 or -1 when unknown)"),
    ("gyro_x", "angular velocity, rad/s, device frame"),
    ("gyro_y", "angular velocity, rad/s, device frame"),
    ("gyro_z", "angular velocity, rad/s, device frame"),
    ("lvel_x", "linear acceleration integrated since the last message, m/s, device frame"),
    ("lvel_y", "linear acceleration integrated since the last message, m/s, device frame"),
    ("lvel_z", "linear acceleration integrated since the last message, m/s, device frame"),
    ("lacc_x", "linear acceleration (gravity removed), m/s^2, device frame"),
    ("lacc_y", "linear acceleration (gravity removed), m/s^2, device frame"),
    ("lacc_z", "linear acceleration (gravity removed), m/s^2, device frame"),
    ("pressure", "barometric pressure, hPa"),
    ("grav_x", "gravity as an accelerometer at rest reads it, m/s^2, device frame"),
    ("grav_y", "gravity as an accelerometer at rest reads it, m/s^2, device frame"),
    ("grav_z", "gravity as an accelerometer at rest reads it, m/s^2, device frame"),
    ("fwd_w", "calibration quaternion: the rotation vector averaged over the calibration hold, w (1 if none)"),
    ("fwd_x", "calibration quaternion, x"),
    ("fwd_y", "calibration quaternion, y"),
    ("fwd_z", "calibration quaternion, z"),
    ("cal_pressure", "calibration pressure: the pressure averaged over the calibration hold, hPa (0 if none)"),
)

#: Field names in wire order.
IMU_FIELDS: tuple[str, ...] = tuple(name for name, _ in IMU_FIELD_DOCS)
#: Column of each field in an ``(N, 28)`` array of samples.
IMU_INDEX: dict[str, int] = {name: i for i, name in enumerate(IMU_FIELDS)}



def field_slice(first: str, last: str) -> slice:
    """Columns ``first`` to ``last`` (inclusive) of an ``(N, 28)`` array of samples."""
    return slice(IMU_INDEX[first], IMU_INDEX[last] + 1)


#: The multi-column fields, as column slices.
CLOCK = field_slice("hour", "nano")
ROTVEC = field_slice("rotvec_w", "rotvec_z")
GYRO = field_slice("gyro_x", "gyro_z")
LVEL = field_slice("lvel_x", "lvel_z")
LACC = field_slice("lacc_x", "lacc_z")
GRAV = field_slice("grav_x", "grav_z")
CAL_QUAT = field_slice("fwd_w", "fwd_z")

ImuSample = NamedTuple("ImuSample", [(name, float) for name in IMU_FIELDS])
ImuSample.__doc__ = "One decoded IMU datagram: the 28 fields of :data:`IMU_FIELDS`, by name."

IMU_PORT = 46000
IMU_DATAGRAM_SIZE = 112
_IMU_STRUCT = struct.Struct(">28f")
#: numpy dtype of the wire values (big-endian float32).
IMU_WIRE_DTYPE = np.dtype(">f4")

#: Near sea level, pressure falls by about this much per metre of height.
HPA_PER_METRE = 0.12

#: The app releases' calibration conventions (``docs/watch-protocol.md``, "Calibration"): "current"
#: (a level hold across the body before streaming), "older" (chest height, then arm forward).
CONVENTIONS = ("current", "older")
#: The current app's level test: the gravity sensor's z reading at least this (screen up, within 6.3 deg).
LEVEL_GRAVITY_Z = 9.75
#: The current app averages each calibration over this long a stretch of level hold.
LEVEL_WINDOW_S = 0.1

AUDIO_PORT = 65001
AUDIO_DATAGRAM_SIZE = 2048
AUDIO_SAMPLE_RATE_HZ = 44_000
AUDIO_SAMPLES_PER_DATAGRAM = AUDIO_DATAGRAM_SIZE // 2
#: numpy dtype of the audio samples (little-endian int16, Android's native order).
AUDIO_WIRE_DTYPE = np.dtype("<i2")

# Reasons a datagram is rejected, as counted in a session's metadata.
REJECT_SIZE = "size"  #: not exactly 112 bytes
REJECT_NONFINITE = "nonfinite"  #: a NaN or an infinity in any field
REJECT_QUATERNION = "quaternion"  #: rotation vector norm far from 1
REJECT_DT = "dt"  #: dt outside [0, 1]
REJECT_AUDIO_SIZE = "audio_size"  #: an audio datagram that is not exactly 2048 bytes
IMU_REJECT_REASONS = (REJECT_SIZE, REJECT_NONFINITE, REJECT_QUATERNION, REJECT_DT)

#: How far from unit length the rotation vector's norm may be before it is rejected.
QUATERNION_NORM_TOLERANCE = 0.05

_SECONDS_PER_DAY = 24 * 3600


def decode_imu(datagram: bytes) -> ImuSample:
    """Decode one 112-byte IMU datagram. Raises ``ValueError`` for any other size."""
    if len(datagram) != IMU_DATAGRAM_SIZE:
        raise ValueError(f"IMU datagram has {len(datagram)} bytes, expected {IMU_DATAGRAM_SIZE}")
    return ImuSample._make(_IMU_STRUCT.unpack(datagram))


def encode_imu(fields: Sequence[float]) -> bytes:
    """Encode 28 field values (an :class:`ImuSample`, a sequence, or a numpy row) as the app does."""
    values = np.asarray(fields, dtype=np.float32)
    if values.shape != (len(IMU_FIELDS),):
        raise ValueError(f"expected {len(IMU_FIELDS)} field values, got shape {values.shape}")
    return values.astype(IMU_WIRE_DTYPE).tobytes()


def decode_imu_array(datagrams: bytes | Sequence[bytes]) -> np.ndarray:
    """Decode many 112-byte datagrams (concatenated, or as a sequence) into an ``(N, 28)`` float32 array."""
    buffer = datagrams if isinstance(datagrams, (bytes, bytearray, memoryview)) else b"".join(datagrams)
    if len(buffer) % IMU_DATAGRAM_SIZE:
        raise ValueError(f"{len(buffer)} bytes is not a whole number of IMU datagrams")
    return np.frombuffer(buffer, dtype=IMU_WIRE_DTYPE).reshape(-1, len(IMU_FIELDS)).astype(np.float32)


def imu_rejection(sample: ImuSample) -> str | None:
    """Return why a decoded sample must be rejected (one of :data:`IMU_REJECT_REASONS`), or ``None``."""
    if not all(math.isfinite(value) for value in sample):
        return REJECT_NONFINITE
    norm = math.sqrt(sample.rotvec_w**2 + sample.rotvec_x**2 + sample.rotvec_y**2 + sample.rotvec_z**2)
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        return REJECT_QUATERNION
    if not 0.0 <= sample.dt <= 1.0:
        return REJECT_DT
    return None


def validate_imu(datagram: bytes) -> tuple[ImuSample | None, str | None]:
    """Decode and check a received datagram: ``(sample, None)`` if good, ``(None, reason)`` if not."""
    if len(datagram) != IMU_DATAGRAM_SIZE:
        return None, REJECT_SIZE
    sample = decode_imu(datagram)
    reason = imu_rejection(sample)
    return (None, reason) if reason else (sample, None)


def watch_clock_s(sample: ImuSample) -> float:
    """The watch's wall-clock time of day of a sample, seconds since local midnight."""
    return sample.hour * 3600.0 + sample.minute * 60.0 + sample.second + sample.nano * 1e-9


def clock_went_backwards(previous_s: float, current_s: float) -> bool:
    """Whether the watch clock stepped back from ``previous_s`` to ``current_s`` (seconds of day).

    A drop of more than half a day is taken as passing midnight, not as going backwards.
    """
    drop = previous_s - current_s
    return 0.0 < drop < _SECONDS_PER_DAY / 2


def is_calibrated(sample: ImuSample) -> bool:
    """Whether the watch had been calibrated when it sent this sample (fields 23..27 are set)."""
    forward = (sample.fwd_w, sample.fwd_x, sample.fwd_y, sample.fwd_z)
    return sample.cal_pressure != 0.0 or forward != (1.0, 0.0, 0.0, 0.0)


def decode_audio(datagram: bytes) -> np.ndarray:
    """Decode one audio datagram into int16 samples (any even length is accepted)."""
    if len(datagram) % 2:
        raise ValueError(f"audio datagram has an odd number of bytes ({len(datagram)})")
    return np.frombuffer(datagram, dtype=AUDIO_WIRE_DTYPE).astype(np.int16)


def encode_audio(samples: np.ndarray) -> bytes:
    """Encode int16 samples as the app sends them (little-endian PCM)."""
    return np.asarray(samples, dtype=np.int16).astype(AUDIO_WIRE_DTYPE).tobytes()


def watch_time_s(fields: np.ndarray) -> np.ndarray:
    """Seconds of the watch's wall clock at each datagram, continuous across midnight.

    Times that span more than half a day must wrap midnight (sessions are far shorter), so then
    the morning's times are moved a day on; this holds whatever order the datagrams came in.
    """
    clock = np.asarray(fields, dtype=np.float64)[:, CLOCK]
    seconds = clock[:, 0] * 3600.0 + clock[:, 1] * 60.0 + clock[:, 2] + clock[:, 3] * 1e-9
    if len(seconds) and seconds.max() - seconds.min() > 43200.0:
        seconds = seconds + 86400.0 * (seconds < 43200.0)
    return seconds


def time_order(fields: np.ndarray) -> np.ndarray:
    """Row order that sorts datagrams by watch time and drops duplicates (UDP reorders and repeats)."""
    times = watch_time_s(fields)
    order = np.argsort(times, kind="stable")
    keep = np.concatenate([[True], np.diff(times[order]) > 0.0])
    return order[keep]
