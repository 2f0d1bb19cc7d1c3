"""The motion check: the estimated wrist's velocity changes against those the watch measures."""

import numpy as np
import pytest

from watchdemo.core.kinematics import arm_positions
from watchdemo.core.rotations import quat_to_matrix, rot_z
from watchdemo.pose.calibration import calibrate
from watchdemo.pose.features import session_features
from watchdemo.pose.motion_check import MOTION_FEATURES, motion_features, recording_motion_features
from watchdemo.sim.virtual_session import make_session


@pytest.fixture(scope="module")
def session():
    """Natural motion of one virtual person: feature rows and the true wrist at each datagram."""
    s = make_session(seconds=20, seed=41)
    subject = s.subject
    features = session_features(s.fields, calibrate(s.fields), subject.upper_arm_m, subject.lower_arm_m)
    _, wrist = arm_positions(
        quat_to_matrix(s.truth["upper_arm_quat"]), quat_to_matrix(s.truth["lower_arm_quat"]),
        subject.upper_arm_m, subject.lower_arm_m,
    )
    return features, wrist


def column(name):
    return MOTION_FEATURES.index(name)


def test_the_true_wrist_moves_as_the_watch_says_and_a_wrong_arm_does_not(session):
    features, wrist = session
    true = motion_features(wrist, features)[0]
    # The same path turned 40 degrees about the shoulder's vertical: the elbow and wrist somewhere else.
    wrong = motion_features(wrist @ rot_z(np.radians(40.0)).T, features)[0]
    residual, measured = column("log_residual_dv_60"), column("log_measured_dv_60")
    moving = true[:, measured] > np.log(0.2)  # windows where the watch's velocity changed by 0.2 m/s or more
    assert moving.mean() > 0.2
    true_residual, wrong_residual = np.exp(true[moving, residual]), np.exp(wrong[moving, residual])
    measured_change = np.exp(true[moving, measured])
    assert np.median(true_residual / measured_change) < 0.3  # the truth agrees with the watch's own moves ...
    assert np.median(wrong_residual) > 2.5 * np.median(true_residual)  # ... a wrong arm does not


def test_a_stream_one_datagram_at_a_time_gets_the_features_of_one_pass(session):
    features, wrist = session
    whole = motion_features(wrist[:400], features[:400])[0]
    state, rows = None, []
    for i in range(400):
        row, state = motion_features(wrist[i : i + 1], features[i : i + 1], state)
        rows.append(row)
    np.testing.assert_allclose(np.concatenate(rows), whole, rtol=0, atol=1e-9)
    halves = motion_features(wrist[150:400], features[150:400], motion_features(wrist[:150], features[:150])[1])[0]
    np.testing.assert_allclose(halves, whole[150:], rtol=0, atol=1e-9)


def test_each_recording_starts_at_rest_on_its_own(session):
    features, wrist = session
    starts = np.r_[np.zeros(300, dtype=int), np.full(200, 300)]
    both = recording_motion_features(wrist[:500], features[:500], starts)
    np.testing.assert_allclose(both[300:], motion_features(wrist[300:500], features[300:500])[0], atol=1e-12)
    first = motion_features(wrist[:5], features[:5])[0][0]
    assert np.allclose(first[: 3 * 3], np.log(1e-3))  # nothing has moved before the first datagram
