"""The watch app's wire format: byte order, field order, validation reasons, audio."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from watchdemo.record import protocol


def valid_row(**values: float) -> np.ndarray:
    """A plausible datagram's fields, with some set by name."""
    row = np.zeros(len(protocol.IMU_FIELDS), dtype=np.float32)
    defaults = {"dt": 0.012, "hour": 13, "minute": 5, "second": 7, "nano": 250_000_000.0, "rotvec_w": 1.0,
                "pressure": 1013.2, "grav_z": 9.81, "fwd_w": 1.0}
    for name, value in {**defaults, **values}.items():
        row[protocol.IMU_INDEX[name]] = value
    return row


def test_datagram_is_28_big_endian_floats_in_table_order():
    values = [float(i) + 0.5 for i in range(28)]
    datagram = struct.pack(">28f", *values)
    sample = protocol.decode_imu(datagram)
    assert sample.dt == 0.5 and sample.nano == 4.5 and sample.rotvec_w == 5.5 and sample.cal_pressure == 27.5
    assert list(sample) == values
    assert protocol.encode_imu(sample) == datagram
    assert protocol.encode_imu(valid_row(dt=1.0))[:4] == b"\x3f\x80\x00\x00"  # 1.0f, most significant byte first


def test_encode_decode_round_trip_keeps_float32_values():
    rng = np.random.default_rng(1)
    rows = rng.normal(size=(5, 28)).astype(np.float32)
    datagrams = [protocol.encode_imu(row) for row in rows]
    assert all(len(d) == protocol.IMU_DATAGRAM_SIZE for d in datagrams)
    np.testing.assert_array_equal(protocol.decode_imu_array(datagrams), rows)
    np.testing.assert_array_equal(protocol.decode_imu_array(b"".join(datagrams)), rows)
    np.testing.assert_array_equal(np.array(protocol.decode_imu(datagrams[2]), dtype=np.float32), rows[2])


def test_wrong_sizes_are_refused():
    with pytest.raises(ValueError):
        protocol.decode_imu(bytes(111))
    with pytest.raises(ValueError):
        protocol.encode_imu(np.zeros(27))
    with pytest.raises(ValueError):
        protocol.decode_imu_array(bytes(113))
    for size in (0, 1, 111, 113, 2048):
        assert protocol.validate_imu(bytes(size)) == (None, protocol.REJECT_SIZE)


@pytest.mark.parametrize(
    ("changes", "reason"),
    [
        ({"gyro_x": math.nan}, protocol.REJECT_NONFINITE),
        ({"pressure": math.inf}, protocol.REJECT_NONFINITE),
        ({"cal_pressure": -math.inf}, protocol.REJECT_NONFINITE),
        ({"rotvec_w": 0.5}, protocol.REJECT_QUATERNION),
        ({"rotvec_w": 1.2}, protocol.REJECT_QUATERNION),
        ({"rotvec_w": 0.0}, protocol.REJECT_QUATERNION),
        ({"dt": -0.001}, protocol.REJECT_DT),
        ({"dt": 1.5}, protocol.REJECT_DT),
    ],
)
def test_bad_values_are_rejected_with_their_reason(changes, reason):
    assert protocol.validate_imu(protocol.encode_imu(valid_row(**changes))) == (None, reason)


@pytest.mark.parametrize("changes", [{}, {"dt": 0.0}, {"dt": 1.0}, {"rotvec_w": 0.6, "rotvec_z": 0.8},
                                     {"rotvec_w": 1.03}, {"rotvec_conf": -1.0}])
def test_good_values_are_accepted(changes):
    sample, reason = protocol.validate_imu(protocol.encode_imu(valid_row(**changes)))
    assert reason is None
    assert sample.dt == pytest.approx(valid_row(**changes)[0])


def test_watch_clock_and_backwards_detection():
    sample = protocol.decode_imu(protocol.encode_imu(valid_row(hour=13, minute=5, second=7, nano=250_000_000)))
    assert protocol.watch_clock_s(sample) == pytest.approx(13 * 3600 + 5 * 60 + 7.25)
    assert protocol.clock_went_backwards(100.0, 99.9)
    assert not protocol.clock_went_backwards(100.0, 100.0)
    assert not protocol.clock_went_backwards(100.0, 100.1)
    assert not protocol.clock_went_backwards(86399.99, 0.01)  # midnight


def test_calibration_is_recognised():
    assert not protocol.is_calibrated(protocol.decode_imu(protocol.encode_imu(valid_row())))
    assert protocol.is_calibrated(protocol.decode_imu(protocol.encode_imu(valid_row(cal_pressure=1013.0))))
    assert protocol.is_calibrated(protocol.decode_imu(protocol.encode_imu(valid_row(fwd_w=0.6, fwd_z=0.8))))


def test_audio_is_little_endian_int16():
    samples = np.array([1, -2, 32767, -32768], dtype=np.int16)
    data = protocol.encode_audio(samples)
    assert data[:4] == b"\x01\x00\xfe\xff"
    np.testing.assert_array_equal(protocol.decode_audio(data), samples)
    assert protocol.AUDIO_SAMPLES_PER_DATAGRAM * 2 == protocol.AUDIO_DATAGRAM_SIZE
    with pytest.raises(ValueError):
        protocol.decode_audio(b"\x00")
