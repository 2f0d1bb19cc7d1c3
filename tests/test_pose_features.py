"""Feature rows from datagrams, and windows that stay inside their recording."""

import numpy as np

from watchdemo.pose.calibration import calibrate
from watchdemo.pose.features import (
    WATCH_FEATURES,
    feature_names,
    session_features,
    sliding_windows,
    window_indices,
)
from watchdemo.sim.virtual_session import make_session


def test_feature_columns_follow_the_authors_order():
    session = make_session(seconds=5, seed=7)
    features = session_features(session.fields, calibrate(session.fields), 0.31, 0.26)
    assert features.shape == (len(session.fields), 22) and features.dtype == np.float32
    assert feature_names(True)[:20] == WATCH_FEATURES and len(feature_names(False)) == 20
    np.testing.assert_array_equal(features[:, 0], session.fields[:, 0])  # dt
    np.testing.assert_array_equal(features[:, 1:4], session.fields[:, 10:13])  # gyro
    sixd = features[:, 13:19]
    np.testing.assert_allclose(np.linalg.norm(sixd[:, :3], axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(np.sum(sixd[:, :3] * sixd[:, 3:], axis=1), 0.0, atol=1e-5)
    np.testing.assert_array_equal(features[:, 20:], np.float32([[0.31, 0.26]]).repeat(len(features), 0))
    # Relative pressure is small (within a metre or so of the chest); absolute pressure is ~1000 hPa.
    assert np.abs(features[:, 19]).max() < 0.3


def test_windows_never_reach_into_the_previous_recording():
    sequence_start = np.array([0, 0, 0, 3, 3, 3, 3])
    windows = window_indices(np.array([1, 3, 4, 6]), sequence_start, 3)
    np.testing.assert_array_equal(windows, [[0, 0, 1], [3, 3, 3], [3, 3, 4], [4, 5, 6]])
    features = np.arange(10, dtype=np.float32)[:, None]
    np.testing.assert_array_equal(sliding_windows(features, 4)[2, :, 0], [0, 0, 1, 2])
