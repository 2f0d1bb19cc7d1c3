"""The virtual watch: byte-exact streaming into the recorder, pacing, loss, audio, truth, CLI."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from test_recorder import RecorderThread, start_cli_recorder

from watchdemo.cli import main
from watchdemo.envs.goals import goal_set
from watchdemo.record import protocol
from watchdemo.record.session_io import read_session
from watchdemo.sim.virtual_session import make_session
from watchdemo.sim.speech import speech_track
from watchdemo.sim.virtual_watch import stream_session

WATCHDEMO = [sys.executable, "-m", "watchdemo.cli"]


@pytest.fixture(scope="module")
def random_session():
    return make_session(task="random", seconds=4, seed=5)


def test_streamed_session_arrives_byte_for_byte(tmp_path, random_session):
    rec = RecorderThread(tmp_path / "s.mcap")
    report = stream_session(random_session, rec.recorder.imu_address, speed=8)
    data = rec.stop()
    assert report.sent == len(random_session.fields) and report.dropped == 0
    np.testing.assert_array_equal(data.fields, random_session.fields)
    assert data.metadata["rejected"] == dict.fromkeys(data.metadata["rejected"], 0)
    assert data.metadata["clock_backwards"] == 0 and data.metadata["calibrated"]


def test_pacing_follows_send_times(tmp_path, random_session):
    speed = 4.0
    rec = RecorderThread(tmp_path / "s.mcap")
    report = stream_session(random_session, rec.recorder.imu_address, speed=speed)
    data = rec.stop()
    expected = random_session.send_time_s / speed
    received = (data.receive_time_ns - data.receive_time_ns[0]) / 1e9
    assert report.seconds == pytest.approx(expected[-1], rel=0.05)
    assert np.median(np.abs(received - (expected - expected[0]))) < 0.005


def test_loss_withholds_a_seeded_fraction(tmp_path, random_session):
    rec = RecorderThread(tmp_path / "s.mcap")
    report = stream_session(random_session, rec.recorder.imu_address, speed=8, loss=0.3, seed=1)
    data = rec.stop()
    np.testing.assert_array_equal(data.fields, random_session.fields[~report.dropped_mask])
    assert report.dropped == report.dropped_mask.sum() == len(random_session.fields) - report.sent
    assert 0.25 < report.dropped / len(random_session.fields) < 0.35
    again = stream_session(random_session, rec.recorder.imu_address, speed=50, loss=0.3, seed=1)
    np.testing.assert_array_equal(again.dropped_mask, report.dropped_mask)


def test_audio_stream_carries_the_microphone_track_sample_for_sample(tmp_path, random_session):
    track = speech_track([], 3.0, snr_db=20, seed=4)
    rec = RecorderThread(tmp_path / "s.mcap", audio=True)
    report = stream_session(random_session, rec.recorder.imu_address, speed=8, audio_to=rec.recorder.audio_address, audio=track)
    data = rec.stop()
    assert report.audio_sent == -(-len(track) // 1024)
    np.testing.assert_array_equal(data.audio[: len(track)], track)
    assert not data.audio[len(track) :].any()  # the last datagram is padded with silence


def test_audio_defaults_to_room_noise_as_long_as_the_session(tmp_path, random_session):
    rec = RecorderThread(tmp_path / "s.mcap", audio=True)
    report = stream_session(random_session, rec.recorder.imu_address, speed=8, audio_to=rec.recorder.audio_address)
    data = rec.stop()
    seconds = random_session.send_time_s[-1]
    assert report.audio_sent == pytest.approx(seconds * protocol.AUDIO_SAMPLE_RATE_HZ / 1024, abs=1)
    np.testing.assert_array_equal(data.audio[: int(seconds * protocol.AUDIO_SAMPLE_RATE_HZ)], speech_track([], seconds))


def test_watch_cli_shelf_demo_into_record_cli_with_truth(tmp_path, free_udp_port):
    out, truth_path = tmp_path / "demo.mcap", tmp_path / "truth.npz"
    recorder = start_cli_recorder(out, free_udp_port)
    watch = subprocess.run(
        [*WATCHDEMO, "watch", "--to", f"127.0.0.1:{free_udp_port}", "--goals", "demo", "--seed", "2",
         "--speed", "25", "--truth", str(truth_path), "--quiet"],
        capture_output=True, text=True, timeout=120,
    )
    assert watch.returncode == 0, watch.stderr
    recorder.terminate()
    assert recorder.wait(timeout=10) == 0
    data = read_session(out)
    truth = np.load(truth_path)
    assert len(data.fields) == len(truth["t"]) == len(truth["wrist"])
    # The watch clock stamps in the truth file are those that arrived.
    np.testing.assert_array_equal(data.fields[:, 1:5], truth["watch_clock"])
    np.testing.assert_allclose(truth["goals_world"], goal_set("demo"))
    assert set(np.unique(truth["demo"])) == {-1, 0, 1, 2, 3, 4, 5}
    for key in ("shoulder", "elbow", "wrist", "upper_arm_quat", "lower_arm_quat", "wrist_world"):
        assert np.all(np.isfinite(truth[key])), key


def test_watch_cli_single_goal(tmp_path, free_udp_port):
    truth_path = tmp_path / "truth.npz"
    status = main(["watch", "--to", f"127.0.0.1:{free_udp_port}", "--task", "shelf", "--goal", "0.47,0.15,0.42",
                   "--speed", "50", "--truth", str(truth_path), "--quiet"])
    assert status == 0
    truth = np.load(truth_path)
    np.testing.assert_allclose(truth["goals_world"], [[0.47, 0.15, 0.42]])
    final_wrist = truth["wrist_world"][truth["demo"] == 0]
    assert np.min(np.linalg.norm(final_wrist - [0.47, 0.15, 0.42], axis=1)) < 0.15


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--motion", "random", "--goal", "0.4,0,0.2"], "takes no --goal"),
        (["--task", "shelf"], "needs goals"),
        (["--goals", "nowhere"], "unknown goal set"),
        (["--goal", "0.4,0,0.2", "--goals", "demo"], "not both"),
        (["--to", "no-such-host.invalid:46000"], "cannot resolve"),
        (["--truth", "/nonexistent-dir/t.npz"], "does not exist"),
        (["--goals", "demo", "--seconds", "5"], "length follows its goals"),
    ],
)
def test_watch_user_errors_are_one_line(capsys, args, message):
    assert main(["watch", "--quiet", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


@pytest.mark.parametrize("args", [["--to", "localhost"], ["--loss", "1.5"], ["--speed", "0"], ["--goal", "1,2"]])
def test_watch_bad_options_exit_2(capsys, args):
    with pytest.raises(SystemExit) as exit_info:
        main(["watch", *args])
    assert exit_info.value.code == 2 and "Traceback" not in capsys.readouterr().err


def test_sensor_statistics_look_like_real_recordings():
    """Pooled over a few simulated subjects, per the protocol page's statistics of real recordings."""
    fields = np.concatenate([make_session(task="random", seconds=40, seed=seed).fields for seed in range(4)])
    column = lambda name: fields[:, protocol.IMU_INDEX[name]].astype(float)  # noqa: E731
    dt = column("dt")[column("dt") < 1.0]
    assert 0.009 < dt.mean() < 0.015 and 0.005 < dt.std() < 0.013  # real: mean 0.012 s, std 0.009 s
    for axis in "xyz":
        # Real: 1.4 .. 1.8 rad/s. Streams now start at the end of the calibration, without the older
        # releases' ten still seconds, and the virtual people move more than the recorded ones.
        assert 1.0 < column(f"gyro_{axis}").std() < 2.5
        assert 1.7 < column(f"lacc_{axis}").std() < 3.6  # real: 2.3 .. 2.8 m/s^2
        assert 2.8 < column(f"grav_{axis}").std() < 5.6  # real: 3.7 .. 4.7 m/s^2
    gravity = fields[:, 20:23].astype(float)
    np.testing.assert_allclose(np.linalg.norm(gravity, axis=1).mean(), 9.81, rtol=0.02)
    calibrated = column("cal_pressure") != 0
    relative = (column("pressure") - column("cal_pressure"))[calibrated]
    assert abs(relative.mean()) < 0.2 and 0.02 < relative.std() < 0.15  # real: mean -0.04, std 0.07 hPa
