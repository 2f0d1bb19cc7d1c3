"""Concatenating recordings: the columns grown block by block hold exactly what the parts held; virtual subjects
made in worker processes are the ones made in one."""

import dataclasses

import numpy as np
import pytest

from watchdemo.pose import dataset
from watchdemo.pose.dataset import PoseDataset
from watchdemo.pose.synthetic import SyntheticSpec, subject_seeds, synthetic_dataset


def _recording(rng: np.random.Generator, rows: int, subject: int) -> PoseDataset:
    return PoseDataset.from_recording(
        rng.normal(size=(rows, 22)),
        rng.normal(size=(rows, 3, 3)),
        rng.normal(size=(rows, 3, 3)),
        rng.uniform(0.27, 0.34),
        rng.uniform(0.23, 0.28),
        subject,
        scored=rng.random(rows) < 0.8,
    )


@pytest.mark.parametrize("block_rows", [8, 64, dataset.BLOCK_ROWS])
def test_recordings_streamed_in_are_concatenated_row_for_row_with_their_offsets(monkeypatch, block_rows):
    monkeypatch.setattr(dataset, "BLOCK_ROWS", block_rows)
    rng = np.random.default_rng(0)
    # Parts within a block, onto its end (1 + 7 rows), over many blocks, and an empty one.
    parts = [_recording(rng, rows, subject) for subject, rows in enumerate([1, 7, 0, 8, 300, 1, 5000, 2])]
    data = PoseDataset.concatenate(part for part in parts)  # a generator, as synthetic_dataset passes
    for field in dataclasses.fields(PoseDataset):
        expected = np.concatenate([getattr(part, field.name) for part in parts])
        if field.name == "sequence_start":
            offsets = np.repeat(np.cumsum([0] + [len(p) for p in parts[:-1]]), [len(p) for p in parts])
            expected = expected + offsets
        got = getattr(data, field.name)
        assert got.dtype == expected.dtype, field.name
        np.testing.assert_array_equal(got, expected, err_msg=field.name)
    assert [stop - start for start, stop in data.recording_bounds()] == [len(p) for p in parts if len(p)]
    again = data.select_subjects([4, 6])
    np.testing.assert_array_equal(again.features, np.concatenate([parts[4].features, parts[6].features]))


def test_concatenating_nothing_says_so():
    with pytest.raises(ValueError, match="no recordings"):
        PoseDataset.concatenate(iter([]))


def test_subjects_made_in_worker_processes_are_the_same_rows_in_the_same_order():
    seeds = subject_seeds("train", 5)
    spec = SyntheticSpec(random_seconds=3, shelf_goals=1, styles=("reaching", "recorded"))
    alone = synthetic_dataset(seeds, spec, progress=False)
    shared = synthetic_dataset(seeds, spec, progress=False, workers=2)
    for field in dataclasses.fields(alone):
        np.testing.assert_array_equal(getattr(shared, field.name), getattr(alone, field.name), err_msg=field.name)
    assert list(np.unique(shared.subject)) == list(seeds)
