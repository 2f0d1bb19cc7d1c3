"""Cross-check with the seed authors' own pipeline: their calibration conventions on our datagrams.

The functions below follow the authors' code (``wear_mocap_ape``, ``estimate/watch_only.py`` and
``utility/transformations.py`` at commit ``f4d41301``), written out here on purpose rather than
taken from :mod:`watchdemo.pose.calibration`: if the virtual watch or our calibration drifts from
the app's convention again, this test, not our own code, says so.

Their global frame is Unity's, left-handed (X right, Y up, Z forward); an Android rotation-vector
quaternion ``(w, x, y, z)`` becomes ``(-w, x, z, y)`` there. The heading is that of the calibration
quaternion's local +Z (device y, 12 o'clock); every orientation is turned by minus that heading
about Y. The watch's device x, along the left forearm towards the hand, is their local +X.
"""

import numpy as np
import pytest

from watchdemo.record.protocol import IMU_INDEX
from watchdemo.sim.virtual_session import PHASES, make_session

ROTVEC = slice(IMU_INDEX["rotvec_w"], IMU_INDEX["rotvec_z"] + 1)
CAL_QUAT = slice(IMU_INDEX["fwd_w"], IMU_INDEX["fwd_z"] + 1)


def hamilton(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    point = np.concatenate([np.zeros(q.shape[:-1] + (1,)), np.broadcast_to(v, q.shape[:-1] + (3,))], axis=-1)
    return hamilton(hamilton(q, point), q * np.array([1.0, -1.0, -1.0, -1.0]))[..., 1:]


def android_to_global(q: np.ndarray) -> np.ndarray:
    return q[..., [0, 1, 3, 2]] * np.array([-1.0, 1.0, 1.0, 1.0])


def authors_forearm_direction(fields: np.ndarray) -> np.ndarray:
    """Unit forearm directions ``(N, 3)`` in our body frame, as the authors' calibration implies them."""
    forward = rotate(android_to_global(fields[0, CAL_QUAT].astype(float)), np.array([0.0, 0.0, 1.0]))
    y_rot = np.arctan2(forward[0], forward[2])
    north = np.array([np.cos(-y_rot / 2), 0.0, np.sin(-y_rot / 2), 0.0])  # their euler_to_quat([0, -y_rot, 0])
    calibrated = hamilton(north, android_to_global(fields[:, ROTVEC].astype(float)))
    x, y, z = np.moveaxis(rotate(calibrated, np.array([1.0, 0.0, 0.0])), -1, 0)
    return np.stack([z, -x, y], axis=-1)  # their (X right, Y up, Z forward) to ours (x forward, y left, z up)


@pytest.mark.parametrize("task", ["random", "shelf"])
@pytest.mark.parametrize("seed", [3, 17])
def test_the_authors_conventions_find_the_true_forearm_in_our_datagrams(task, seed):
    kwargs = dict(task="shelf", goals_world=np.array([[0.47, -0.2, 0.42], [0.47, 0.2, 0.62]])) if task == "shelf" else dict(seconds=40)
    session = make_session(seed=seed, **kwargs)
    truth = session.truth["wrist"] - session.truth["elbow"]
    truth /= np.linalg.norm(truth, axis=1, keepdims=True)
    implied = authors_forearm_direction(session.fields)
    moving = np.isin(session.truth["phase"], [PHASES[name] for name in ("random", "demo", "place", "return")])
    error = np.degrees(np.arccos(np.clip((implied * truth).sum(axis=1), -1.0, 1.0)))[moving]
    # The watch sits a little crooked on the wrist (device x up to 10 degrees off the forearm) and
    # people hold it only roughly parallel to the hip (the heading a few degrees off); a convention
    # off by a right angle, as the older releases' device x is, is 90 degrees off.
    assert np.median(error) < 15.0
    assert np.percentile(error, 90) < 20.0


def test_the_check_fails_on_the_older_releases_calibration():
    """The same check on an older-release recording is a right angle off: it can fail."""
    session = make_session(seconds=30, seed=3, app_version="older")
    rows = np.flatnonzero(session.fields[:, IMU_INDEX["cal_pressure"]] != 0)
    calibrated = session.fields[rows]
    truth = (session.truth["wrist"] - session.truth["elbow"])[rows]
    truth /= np.linalg.norm(truth, axis=1, keepdims=True)
    error = np.degrees(np.arccos(np.clip((authors_forearm_direction(calibrated) * truth).sum(axis=1), -1.0, 1.0)))
    assert np.median(error) > 60.0
