"""The seed authors' CSV format: our data survives export and import through their frames."""

import numpy as np
import pytest

from watchdemo.core.errors import UserError
from watchdemo.pose.synthetic import SyntheticSpec, subject_seeds, synthetic_dataset
from watchdemo.pose.wearmocap import export_csv, import_csv, import_csv_files, read_csv


@pytest.fixture(scope="module")
def data():
    return synthetic_dataset(subject_seeds("train", 2), SyntheticSpec(random_seconds=4, shelf_goals=1), progress=False)


def test_export_then_import_gives_back_features_and_positions(data, tmp_path):
    paths = export_csv(data, tmp_path)
    assert len(paths) == 4  # two subjects, a random-motion and a shelf recording each
    back = import_csv_files([tmp_path])
    assert len(back) == len(data)
    order = np.argsort([p.name for p in paths])  # the import reads files in sorted order
    rows = np.concatenate([np.arange(*data.recording_bounds()[i]) for i in order])
    np.testing.assert_allclose(back.features, data.features[rows], atol=2e-5)
    for ours, theirs in zip(back.positions(), data.positions()):
        np.testing.assert_allclose(ours, theirs[rows], atol=1e-5)
    np.testing.assert_allclose(back.upper, data.upper[rows], atol=1e-5)


def test_their_frame_is_left_handed_y_up_z_forward(data, tmp_path):
    path = export_csv(data, tmp_path)[0]
    columns = read_csv(path)
    start, stop = data.recording_bounds()[0]
    _, wrist = data.positions()
    hand = np.stack([columns[f"gt_hand_orig_cal_{a}"] - columns[f"gt_uarm_orig_cal_{a}"] for a in "xyz"], 1)
    np.testing.assert_allclose(hand[:, 2], wrist[start:stop, 0], atol=1e-6)  # their Z = our forward x
    np.testing.assert_allclose(hand[:, 0], -wrist[start:stop, 1], atol=1e-6)  # their X = our right = -y
    np.testing.assert_allclose(hand[:, 1], wrist[start:stop, 2], atol=1e-6)  # their Y = our up z


def test_segment_columns_follow_their_six_d_layout_and_kinematics(data, tmp_path):
    """Their 6-D is the matrix's first two columns read row by row, and their bone is (-length, 0, 0):
    so columns 1, 3, 5 of the forearm's 6-D, times minus its length, run from the elbow to the hand."""
    columns = read_csv(export_csv(data, tmp_path)[0])
    xyz = lambda name: np.stack([columns[f"{name}_{a}"] for a in "xyz"], 1)  # noqa: E731
    forearm = xyz("gt_hand_orig_cal") - xyz("gt_larm_orig_cal")
    upper_arm = xyz("gt_larm_orig_cal") - xyz("gt_uarm_orig_cal")
    for bone, prefix in ((forearm, "gt_larm_6drr_cal"), (upper_arm, "gt_uarm_6drr_cal")):
        first_column = np.stack([columns[f"{prefix}_{i}"] for i in (1, 3, 5)], 1)
        length = np.linalg.norm(bone, axis=1, keepdims=True)
        np.testing.assert_allclose(-length * first_column, bone, atol=1e-5)


def test_files_that_are_not_in_their_format_are_user_errors(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(UserError, match="missing columns"):
        import_csv(bad)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(UserError, match="no CSV files"):
        import_csv_files([empty])
    with pytest.raises(UserError, match="no such file"):
        import_csv_files([tmp_path / "missing.csv"])
