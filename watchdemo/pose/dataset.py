"""Pose training data: watch features with the true arm pose, recording by recording.

A :class:`PoseDataset` concatenates recordings (of virtual subjects, or imported from the seed
authors' CSV files). Every row is one datagram with its feature vector (all columns of
:func:`watchdemo.pose.features.feature_names` with arm lengths) and the true segment rotations;
``sequence_start`` keeps windows inside their recording and ``subject`` is the unit of splitting.
"""

from __future__ import annotations

import dataclasses
import os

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
    def concatenate(cls, parts: list[PoseDataset]) -> PoseDataset:
        """Recordings one after another (their row offsets are fixed up)."""
        offsets = np.cumsum([0] + [len(p) for p in parts[:-1]])
        fields = {f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in dataclasses.fields(cls)}
        fields["sequence_start"] = np.concatenate([p.sequence_start + o for p, o in zip(parts, offsets)])
        return cls(**fields)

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
