"""Calibration under the current app's level hold and the older releases' two steps."""

import dataclasses

import numpy as np
import pytest

from watchdemo.core.errors import UserError
from watchdemo.core.rotations import quat_multiply
from watchdemo.pose.calibration import (
    CALIBRATION_HOLD,
    calibrate,
    calibration_changes,
    calibration_from_fields,
    estimate_calibration,
    infer_convention,
    worn_wrist,
)
from watchdemo.pose.holds import still_holds
from watchdemo.record.protocol import IMU_INDEX
from watchdemo.sim.virtual_human import sample_subject
from watchdemo.sim.virtual_session import PHASES, make_session

CAL_QUAT = slice(IMU_INDEX["fwd_w"], IMU_INDEX["fwd_z"] + 1)
ROTVEC = slice(IMU_INDEX["rotvec_w"], IMU_INDEX["rotvec_z"] + 1)


def _angle_deg(a: float, b: float) -> float:
    return abs(np.degrees(np.angle(np.exp(1j * (a - b)))))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_current_app_streams_from_its_level_hold_with_the_calibration_in_every_datagram(seed):
    session = make_session(seconds=5, seed=seed)
    fields = session.fields
    assert np.all(fields[:, IMU_INDEX["cal_pressure"]] != 0.0)
    assert session.truth["phase"][0] == PHASES["calib_level"]
    assert fields[0, IMU_INDEX["grav_z"]] > 9.4 and fields[0, IMU_INDEX["dt"]] == 1.0
    # The app's loop replaces the calibration at most once after the stream starts.
    assert len(calibration_changes(fields)) <= 1
    calibration = calibrate(fields, "current")
    assert calibration.convention == "current" and calibration.source == "watch"
    # Device y points forward in the hold: its heading is the facing direction, to within how
    # far from parallel to the hip people hold the forearm.
    assert _angle_deg(calibration.heading_rad, session.subject.heading_rad) < 15.0
    # Taken as the older releases' device x, the heading would be a right angle off.
    older = calibration_from_fields(fields, "older")
    assert 75.0 < _angle_deg(older.heading_rad, session.subject.heading_rad) < 105.0


@pytest.mark.parametrize("app_version", ["current", "older"])
@pytest.mark.parametrize("seed", [1, 2])
def test_estimated_calibration_matches_the_watchs_own(app_version, seed):
    sent = make_session(seconds=5, seed=seed, app_version=app_version)
    silent = make_session(seconds=5, seed=seed, send_calibration=False, app_version=app_version)
    watch = calibration_from_fields(sent.fields, app_version)
    assert watch is not None and calibration_from_fields(silent.fields, app_version) is None
    estimated = estimate_calibration(silent.fields, app_version)
    assert estimated.source == "estimated" and estimated.convention == app_version
    # The current app's stream shows only the end of its hold, after the tap on "Stream IMU".
    assert _angle_deg(estimated.heading_rad, watch.heading_rad) < 5.0
    # The current app averages only 100 ms (two or three barometer readings): references taken in
    # two such windows differ by up to a few hundredths of a hPa.
    assert abs(estimated.reference_pressure_hpa - watch.reference_pressure_hpa) < 0.05


def test_the_reference_pressure_is_the_watch_height_in_the_level_hold():
    """Relative pressure reads zero at the hold and tracks the wrist's height after it."""
    session = make_session(seconds=20, seed=5)
    calibration = calibrate(session.fields, "current")
    relative = calibration.relative_pressure(session.fields[:, IMU_INDEX["pressure"]])
    hold = session.truth["phase"] == PHASES["calib_level"]
    assert abs(relative[hold].mean()) < 0.03
    height = session.truth["wrist"][:, 2] - session.truth["wrist"][hold, 2].mean()
    assert np.corrcoef(relative, height)[0, 1] < -0.5


def test_the_older_releases_take_the_heading_from_the_arm_forward_hold():
    session = make_session(seconds=5, seed=5, app_version="older")
    calibration = calibrate(session.fields, "older")
    forward = session.truth["phase"] == PHASES["calib_forward"]
    chest = session.truth["phase"] == PHASES["calib_chest"]
    device_x = calibration.orientation(session.fields[forward][:, ROTVEC])[:, :, 0]
    assert device_x[:, 0].mean() > 0.95  # the arm stretched forward points along the body's +x
    relative = calibration.relative_pressure(session.fields[:, IMU_INDEX["pressure"]])
    # The chest reference is moved down to the current app's level-hold height.
    assert relative[chest].mean() == pytest.approx(-0.12 * 0.12, abs=0.01)


@pytest.mark.parametrize("app_version", ["current", "older"])
def test_the_convention_is_read_off_the_recording_when_the_metadata_does_not_say(app_version):
    session = make_session(seconds=8, seed=11, app_version=app_version)
    convention, evidence = infer_convention(session.fields)
    assert convention == app_version and evidence
    for unstated in (None, "0.4.x"):
        calibration = calibrate(session.fields, unstated)
        assert calibration.convention == app_version and calibration.convention_source == "inferred"
        assert "app version not stated" in calibration.notes[0]
    other = "older" if app_version == "current" else "current"
    contradicted = calibrate(session.fields, other)
    assert contradicted.convention == other and contradicted.convention_source == "metadata"
    assert any(f"looks like the {app_version} app" in note for note in contradicted.notes)
    assert calibrate(session.fields, app_version).notes == ()


def test_a_calibration_that_changes_mid_stream_is_noted_and_the_first_is_kept():
    session = make_session(seconds=10, seed=12)
    fields = session.fields.copy()
    first = calibrate(fields, "current")
    # As if the watch had been held level again later, facing 90 degrees to the left.
    turn = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    fields[400:, CAL_QUAT] = quat_multiply(turn, fields[400, CAL_QUAT])
    changed = calibrate(fields, "current")
    assert changed.heading_rad == pytest.approx(first.heading_rad)
    assert any("changed during the recording" in note and "(90 deg)" in note for note in changed.notes)


@pytest.mark.parametrize("app_version", ["current", "older"])
def test_recording_without_calibration_is_a_user_error(app_version):
    session = make_session(seconds=8, seed=6, calibrate=False, send_calibration=False)
    with pytest.raises(UserError, match="calibrat"):
        calibrate(session.fields, app_version)


def test_a_twitch_does_not_split_an_older_hold(monkeypatch):
    """A 40 ms twitch in the middle of the chest-height step: still one hold, still a calibration."""
    session = make_session(seconds=3, seed=4, send_calibration=False, app_version="older")
    chest = np.flatnonzero(session.truth["phase"] == PHASES["calib_chest"])
    fields = session.fields.copy()
    middle = chest[len(chest) // 2]
    fields[middle : middle + 3, IMU_INDEX["gyro_x"] : IMU_INDEX["gyro_z"] + 1] += 1.0
    elapsed = np.cumsum(np.clip(fields[:, IMU_INDEX["dt"]], 0.0, 0.1))
    first = still_holds(fields, elapsed, CALIBRATION_HOLD)[0]
    assert first[0] <= chest[0] + 30 and first[1] >= chest[-1] - 30
    assert estimate_calibration(fields, "older").source == "estimated"
    unmerged = dataclasses.replace(CALIBRATION_HOLD, merge_gap_s=0.0)  # the twitch does split the raw holds
    monkeypatch.setattr("watchdemo.pose.calibration.CALIBRATION_HOLD", unmerged)
    with pytest.raises(UserError, match="calibrat"):
        estimate_calibration(fields, "older")


@pytest.mark.parametrize("task", ["random", "shelf"])
@pytest.mark.parametrize("app_version", ["current", "older"])
@pytest.mark.parametrize("seed", range(4))
def test_the_recording_shows_which_wrist_the_watch_is_on(task, app_version, seed):
    subject = sample_subject(np.random.default_rng(seed))
    goals = np.array([[0.47, -0.2, 0.42], [0.47, 0.2, 0.62]])
    for wrist in ("left", "right"):
        kwargs = dict(seed=seed, subject=dataclasses.replace(subject, wrist=wrist), app_version=app_version)
        kwargs.update(task="shelf", goals_world=goals) if task == "shelf" else kwargs.update(seconds=15)
        sent = make_session(**kwargs)
        silent = make_session(**kwargs, send_calibration=False)
        assert calibrate(sent.fields, app_version).wrist == wrist
        assert calibrate(silent.fields, app_version).wrist == wrist
        assert sent.recording_metadata()["handedness"] == wrist


def test_wrist_is_unknown_without_a_chest_hold():
    session = make_session(seconds=8, seed=6, calibrate=False, send_calibration=False)
    fake = calibration_from_fields(make_session(seconds=3, seed=6, app_version="older").fields, "older")
    assert worn_wrist(session.fields, fake) is None
