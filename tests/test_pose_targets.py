"""The four prediction targets encode the true arm pose and decode back to the true positions."""

import numpy as np
import pytest

from watchdemo.core.kinematics import JOINT_LIMITS, arm_positions, joint_rotations
from watchdemo.pose.targets import (
    TARGET_SIZES,
    TARGETS,
    decode_positions,
    encode_targets,
)


@pytest.mark.parametrize("target", TARGETS)
def test_round_trip_gives_the_true_positions(target):
    rng = np.random.default_rng(0)
    joints = rng.uniform(JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1], size=(500, 5))
    rotations = joint_rotations(joints)
    upper_len, lower_len = rng.uniform(0.25, 0.35, 500), rng.uniform(0.2, 0.3, 500)
    values = encode_targets(target, rotations.upper, rotations.lower, upper_len, lower_len)
    assert values.shape == (500, TARGET_SIZES[target])
    elbow, wrist = decode_positions(target, values, upper_len, lower_len)
    true_elbow, true_wrist = arm_positions(rotations.upper, rotations.lower, upper_len, lower_len)
    np.testing.assert_allclose(elbow, true_elbow, atol=1e-5)
    np.testing.assert_allclose(wrist, true_wrist, atol=1e-5)


def test_quaternion_target_has_nonnegative_w_and_unknown_target_fails():
    rotations = joint_rotations(np.radians([[170.0, 0, 0, 90, 0]]))
    values = encode_targets("quat", rotations.upper, rotations.lower, 0.3, 0.25)
    assert values[0, 0] >= 0 and values[0, 4] >= 0
    with pytest.raises(ValueError, match="sixd"):
        encode_targets("euler", rotations.upper, rotations.lower, 0.3, 0.25)
