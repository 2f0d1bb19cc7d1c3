"""The four prediction targets encode the true arm pose and decode back to the true positions."""

import numpy as np
import pytest

from watchdemo.core.kinematics import JOINT_LIMITS, arm_positions, joint_rotations
from watchdemo.core.rotations import sixd_to_matrix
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


def test_a_raw_network_output_decodes_through_its_gram_schmidt_rotation():
    # Network outputs are not unit vectors: the bones point along the first column of the rotation
    # Gram-Schmidt makes of them (what the positions would be through the whole matrix).
    values = np.random.default_rng(1).normal(size=(200, 12))
    elbow, wrist = decode_positions("sixd", values, 0.3, 0.25)
    upper, lower = sixd_to_matrix(values[:, :6]), sixd_to_matrix(values[:, 6:])
    np.testing.assert_allclose(elbow, 0.3 * upper[:, :, 0], atol=1e-9)
    np.testing.assert_allclose(wrist - elbow, 0.25 * lower[:, :, 0], atol=1e-9)
