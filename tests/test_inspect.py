"""Reading sessions back: ``read_session`` on whole and cut files, ``copy_session``, and ``watchdemo inspect``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from watchdemo.cli import main
from watchdemo.core.placement import Placement
from watchdemo.record import protocol
from watchdemo.record import session_io as sio
from watchdemo.record.inspect import summarize

T0 = 1_700_000_000_000_000_000  # ns


def calibrated_rows(n: int) -> np.ndarray:
    rows = np.zeros((n, 28), dtype=np.float32)
    rows[:, protocol.IMU_INDEX["dt"]] = 0.01
    rows[:, protocol.IMU_INDEX["rotvec_w"]] = 1.0
    rows[:, protocol.IMU_INDEX["pressure"]] = 1000.0 + 0.01 * np.arange(n)
    rows[:, 23:27] = [0.6, 0.0, 0.0, 0.8]
    rows[:, protocol.IMU_INDEX["cal_pressure"]] = 1000.5
    return rows


def write_session(path, times_ns, rows, flush_every: int = 0, **metadata) -> None:
    """A session file as the recorder writes it, with chosen receive times."""
    writer = sio.SessionWriter(path, {"placement": Placement(shoulder=(0.3, 0.0, 0.4)).to_dict(), **metadata})
    for i, (t, row) in enumerate(zip(times_ns, rows)):
        datagram = protocol.encode_imu(row)
        writer.write_raw(sio.TOPIC_IMU_RAW, int(t), datagram, sio.IMU_RAW_ENCODING)
        writer.write_json(sio.TOPIC_IMU, sio.IMU_SCHEMA_NAME, sio.IMU_SCHEMA, int(t), protocol.decode_imu(datagram)._asdict())
        if flush_every and (i + 1) % flush_every == 0:
            writer.write_json(sio.TOPIC_STATUS, sio.STATUS_SCHEMA_NAME, sio.STATUS_SCHEMA, int(t), {"accepted": i + 1})
            writer.flush()
    writer.update_metadata({"accepted": len(rows), "rejected": {"size": 2, "dt": 1}, "clock_backwards": 1})
    writer.close()


def test_summary_counts_rate_gaps_rejections_and_calibration(tmp_path):
    times = T0 + np.arange(200) * 10_000_000  # 100 Hz for 2 s ...
    times[120:] += 250_000_000  # ... with one 260 ms gap
    times[180:] += 150_000_000  # ... and one 160 ms gap
    write_session(tmp_path / "s.mcap", times, calibrated_rows(200), subject="ada")
    summary = summarize(sio.read_session(tmp_path / "s.mcap"))
    assert summary["samples"] == 200 and summary["complete"]
    assert summary["duration_s"] == pytest.approx(1.99 + 0.4)
    assert summary["mean_rate_hz"] == pytest.approx(199 / 2.39)
    assert [round(g["length_s"], 3) for g in summary["gaps"]] == [0.26, 0.16]
    assert summary["gaps"][0]["at_s"] == pytest.approx(1.19)
    assert summary["rejected"] == {"size": 2, "dt": 1} and summary["clock_backwards"] == 1
    calibration = summary["calibration"]
    assert calibration["calibrated"] and calibration["pressure_hpa"] == pytest.approx(1000.5)
    assert calibration["quaternion_wxyz"] == pytest.approx([0.6, 0.0, 0.0, 0.8])
    assert list(summary["placement"]["shoulder"]) == [0.3, 0.0, 0.4] and summary["subject"] == "ada"
    assert set(summary["channels"]) == {sio.TOPIC_IMU_RAW, sio.TOPIC_IMU}


def test_inspect_cli_text_and_json(tmp_path, capsys):
    write_session(tmp_path / "s.mcap", T0 + np.arange(50) * 12_000_000, calibrated_rows(50))
    assert main(["inspect", str(tmp_path / "s.mcap")]) == 0
    text = capsys.readouterr().out
    assert "samples      50" in text and "rejected     3 (size 2, dt 1)" in text and "/watch/imu_raw" in text
    assert main(["inspect", str(tmp_path / "s.mcap"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["samples"] == 50 and summary["mean_rate_hz"] == pytest.approx(1 / 0.012)
    assert not (summary["damaged"] or summary["truncated"]) and summary["lost_seconds"] == 0 and summary["lost_messages"] == 0
    assert summary["lost_ranges"] == [] and summary["unreadable"] == [] and "lost" not in text


def test_a_cut_file_yields_every_flushed_chunk(tmp_path):
    rows = calibrated_rows(300)
    write_session(tmp_path / "whole.mcap", T0 + np.arange(300) * 10_000_000, rows, flush_every=50)
    whole = (tmp_path / "whole.mcap").read_bytes()
    # Cut inside the data: at every such point, what is read is an exact prefix of what was written.
    lengths = []
    for fraction in (0.2, 0.45, 0.7, 0.95):
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(whole[: int(len(whole) * fraction)])
        data = sio.read_session(cut)
        assert not data.complete
        np.testing.assert_array_equal(data.fields, rows[: len(data.fields)])
        assert len(data.fields) % 50 == 0
        assert data.metadata["accepted"] == len(data.fields)  # the last status message
        assert data.lost.truncated and not data.lost.damaged
        lengths.append(len(data.fields))
    assert lengths == sorted(lengths) and lengths[-1] >= 250


@pytest.mark.parametrize("content", [b"", b"not an mcap file at all", b"\x89MCAP0\r"])
def test_unreadable_files_are_one_clear_line(tmp_path, capsys, content):
    (tmp_path / "bad.mcap").write_bytes(content)
    assert main(["inspect", str(tmp_path / "bad.mcap")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not an MCAP session file" in err


def test_missing_file_is_one_clear_line(tmp_path, capsys):
    assert main(["inspect", str(tmp_path / "nope.mcap")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_copy_session_keeps_everything_and_takes_new_channels(tmp_path):
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    rows = calibrated_rows(30)
    times = T0 + np.arange(30) * 10_000_000
    write_session(tmp_path / "s.mcap", times, rows, subject="ada")
    with sio.copy_session(tmp_path / "s.mcap", tmp_path / "s2.mcap", {"pose_model": "lstm"}) as writer:
        writer.write_event(int(times[3]), "start", goal=[0.47, 0.0, 0.17])
        writer.write_event(int(times[20]), "stop")
        update = SceneUpdate()
        update.entities.add().id = "arm"
        writer.write_protobuf("/pose/scene", int(times[5]), update)
        writer.write_json("/pose/wrist", "Point", {"type": "object"}, int(times[5]), {"x": 1.0})
    copy = sio.read_session(tmp_path / "s2.mcap")
    np.testing.assert_array_equal(copy.fields, rows)
    np.testing.assert_array_equal(copy.receive_time_ns, times)
    assert copy.metadata["subject"] == "ada" and copy.metadata["pose_model"] == "lstm" and copy.complete
    assert copy.events == [
        {"t_ns": int(times[3]), "kind": "start", "goal": [0.47, 0.0, 0.17]},
        {"t_ns": int(times[20]), "kind": "stop", "goal": None},
    ]
    assert copy.channels["/pose/scene"].schema == "foxglove.SceneUpdate"
    scene = next(m for m in sio.iter_messages(tmp_path / "s2.mcap", ["/pose/scene"]))
    assert SceneUpdate.FromString(scene.data).entities[0].id == "arm"
    with pytest.raises(Exception, match="different file"):
        sio.copy_session(tmp_path / "s.mcap", tmp_path / "s.mcap")


def test_metadata_values_round_trip_through_json_strings():
    values = {"subject": "123", "upper_arm_m": 0.3, "handedness": None, "placement": {"shoulder": [1, 2, 3]}}
    encoded = sio.encode_metadata(values)
    assert all(isinstance(v, str) for v in encoded.values())
    assert sio.decode_metadata(encoded) == values
    assert sio.decode_metadata({"note": "plain text"}) == {"note": "plain text"}
