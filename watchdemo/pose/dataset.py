"""Pose training data: watch features with the true arm pose, recording by recording.

A :class:`PoseDataset` concatenates recordings (of virtual subjects, or imported from the seed
authors' CSV files). Every row is one datagram with its feature vector (all columns of
:func:`watchdemo.pose.features.feature_names` with arm lengths) and the true segment rotations;
``sequence_start`` keeps windows inside their recording and ``subject`` is the unit of splitting.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterable

import numpy as np

from watchdemo.core.kinematics import arm_positions


@dataclasses.dataclass
class PoseDataset:
    """Rows of features and ground truth; see the module docstring.

    Attributes:
        features: ``(N, 22)`` float32, watch features then upper and lower arm length.
        upper, lower: ``(N, 3, 3)`` float32 segment rotations into the body frame.
        upper_len, lower_len: ``(N,)`` float32 arm lengths, metres.
        sequence_start: ``(N,)`` int64, the first row of each row's recording.
        subject: ``(N,)`` int64 subject id.
        scored: ``(N,)`` bool, rows that count in evaluation (e.g. not the calibration holds).
    """

    features: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    upper_len: np.ndarray
    lower_len: np.ndarray
    sequence_start: np.ndarray
    subject: np.ndarray
    scored: np.ndarray

    def __len__(self) -> int:
        return len(self.features)

    @classmethod
    def from_recording(
        cls, features, upper, lower, upper_len: float, lower_len: float, subject: int, scored=None
    ) -> PoseDataset:
        """One recording of one subject (every row scored unless ``scored`` says otherwise)."""
        n = len(features)
        return cls(
            features=np.asarray(features, dtype=np.float32),
            upper=np.asarray(upper, dtype=np.float32),
            lower=np.asarray(lower, dtype=np.float32),
            upper_len=np.full(n, upper_len, dtype=np.float32),
            lower_len=np.full(n, lower_len, dtype=np.float32),
            sequence_start=np.zeros(n, dtype=np.int64),
            subject=np.full(n, subject, dtype=np.int64),
            scored=np.ones(n, dtype=bool) if scored is None else np.asarray(scored, dtype=bool),
        )

    @classmethod
    def concatenate(cls, parts: Iterable[PoseDataset]) -> PoseDataset:
        """Recordings one after another (their row offsets are fixed up).

        Each part is copied into columns that grow block by block as it arrives (:class:`_GrowingColumn`),
        so an iterator of parts, a generator that makes each recording in turn, holds one part
        beside the result rather than all of them and the result at once.
        """
        columns = {f.name: _GrowingColumn() for f in dataclasses.fields(cls)}
        rows = 0
        for part in parts:
            for name, column in columns.items():
                values = getattr(part, name)
                column.append(values + rows if name == "sequence_start" else values)
            rows += len(part)
        if rows == 0:
            raise ValueError("no recordings to concatenate")
        return cls(**{name: column.finish() for name, column in columns.items()})

    def recording_bounds(self) -> list[tuple[int, int]]:
        """Row ranges ``[start, stop)`` of the recordings, in order."""
        starts = np.flatnonzero(self.sequence_start == np.arange(len(self)))
        return list(zip(starts.tolist(), starts[1:].tolist() + [len(self)]))

    def select_subjects(self, subjects, exclude: bool = False) -> PoseDataset:
        """The recordings of ``subjects`` (or, with ``exclude``, of every other subject)."""
        wanted = set(int(s) for s in subjects)
        parts = []
        for start, stop in self.recording_bounds():
            if (int(self.subject[start]) in wanted) != exclude:
                part = {f.name: getattr(self, f.name)[start:stop] for f in dataclasses.fields(self)}
                part["sequence_start"] = part["sequence_start"] - start
                parts.append(PoseDataset(**part))
        if not parts:
            raise ValueError("no recordings of the selected subjects")
        return PoseDataset.concatenate(parts)

    def positions(self) -> tuple[np.ndarray, np.ndarray]:
        """True elbow and wrist positions ``(N, 3)``, body frame, metres."""
        return arm_positions(
            self.upper.astype(np.float64), self.lower.astype(np.float64), self.upper_len, self.lower_len
        )

    def save(self, path: str | os.PathLike) -> None:
        """Write to a compressed ``.npz`` file."""
        np.savez_compressed(path, **dataclasses.asdict(self))

    @classmethod
    def load(cls, path: str | os.PathLike) -> PoseDataset:
        """Read a file written by :meth:`save`."""
        with np.load(path) as data:
            return cls(**{f.name: data[f.name] for f in dataclasses.fields(cls)})


#: Rows per block of a column being concatenated (:class:`_GrowingColumn`).
BLOCK_ROWS = 1 << 20


class _GrowingColumn:
    """Rows appended to one column, a block at a time.

    Each block of :data:`BLOCK_ROWS` rows is allocated empty, so the system commits its pages only as
    rows land in them, and :meth:`finish` copies the blocks into the whole column one by one, freeing
    each as it goes: the rows are held once, and one block twice, while the column grows and while it
    is joined. (A buffer doubled by ``ndarray.resize`` would not do: numpy zero-fills what it adds,
    which commits the whole doubled buffer; at 3,200 virtual subjects it held 12.4 GB, twice the rows:
    ``experiments/results/bench_training_memory_3200_resize.json``.)
    """

    def __init__(self) -> None:
        self.blocks: list[np.ndarray] = []
        self.size = 0

    def append(self, values: np.ndarray) -> None:
        done = 0
        while done < len(values):
            if self.size == len(self.blocks) * BLOCK_ROWS:
                self.blocks.append(np.empty((BLOCK_ROWS, *values.shape[1:]), dtype=values.dtype))
            at = self.size - (len(self.blocks) - 1) * BLOCK_ROWS
            count = min(BLOCK_ROWS - at, len(values) - done)
            self.blocks[-1][at : at + count] = values[done : done + count]
            done += count
            self.size += count

    def finish(self) -> np.ndarray:
        """The rows appended, as one array (the blocks are released as they are copied into it)."""
        column = np.empty((self.size, *self.blocks[0].shape[1:]), dtype=self.blocks[0].dtype)
        blocks, self.blocks = self.blocks, []
        for k in range(len(blocks)):
            block, blocks[k] = blocks[k], None
            rows = slice(k * BLOCK_ROWS, min((k + 1) * BLOCK_ROWS, self.size))
            column[rows] = block[: rows.stop - rows.start]
        return column
