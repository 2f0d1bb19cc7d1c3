"""The seed authors' CSV format (their watch-only data set): import for training, export of ours.

Column names are those of the authors' own description of their data set. Their body frame is
left-handed: X along the right arm in a T-pose, Y up, Z forward, origin at the hip. Ours
(``docs/frames-and-files.md``) is right-handed: x forward, y left, z up, origin at the left shoulder. The conversion happens here
and nowhere else:

- vectors: ``v_ours = M v_theirs`` with ``M`` mapping (X, Y, Z) to (-y, z, x); positions are taken
  relative to their shoulder column ``gt_uarm_orig_cal``.
- the watch orientation ``sw_6drr_cal``: their code re-expresses Android's device frame with its
  y and z axes swapped (``android_quat_to_global``), so ``R_ours = M R_theirs S`` with ``S`` that swap.
- segment rotations ``gt_*arm_6drr_cal``: ``R_ours = M R_theirs P``, where ``P`` makes our segment
  x axis their bone axis. On import the bone axis is read off the data (the signed axis of their
  segment frame that points from joint to joint); on export it is their left arm's ``-X``.

Only the bone direction of a segment is fixed by this; the roll about the bone follows the
authors' segment frames, so a model trained on imported data should be trained on it alone (or
with targets that do not depend on roll, such as ``xyz``). Exported files carry a watch clock
counted from zero and a fixed shoulder offset from the hip (:data:`EXPORT_SHOULDER_FROM_HIP`).
Only the standard library's ``csv`` is used: a file is a plain table with a header row.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from watchdemo.core.errors import UserError, one_line
from watchdemo.core.files import atomic_path
from watchdemo.core.rotations import matrix_to_sixd, sixd_to_matrix
from watchdemo.core.wearmocap_frame import M, S, from_their_sixd, to_their_sixd
from watchdemo.pose.dataset import PoseDataset

_XYZ = ("x", "y", "z")
INPUT_COLUMNS: tuple[str, ...] = (
    "sw_dt",
    "sw_h", "sw_m", "sw_s", "sw_ns",
    *(f"sw_gyro_{a}" for a in _XYZ),
    *(f"sw_lvel_{a}" for a in _XYZ),
    *(f"sw_lacc_{a}" for a in _XYZ),
    *(f"sw_grav_{a}" for a in _XYZ),
    *(f"sw_6drr_cal_{i}" for i in range(1, 7)),
    "sw_pres_cal",
)
TARGET_COLUMNS: tuple[str, ...] = (
    *(f"gt_larm_6drr_cal_{i}" for i in range(1, 7)),
    *(f"gt_uarm_6drr_cal_{i}" for i in range(1, 7)),
    *(f"gt_hand_orig_cal_{a}" for a in _XYZ),
    *(f"gt_larm_orig_cal_{a}" for a in _XYZ),
    *(f"gt_uarm_orig_cal_{a}" for a in _XYZ),
)
COLUMNS = INPUT_COLUMNS + TARGET_COLUMNS

#: Bone axis of their left-arm segments when exporting: -X (the left arm points to -X in a T-pose).
EXPORT_BONE_P = np.diag([-1.0, 1.0, 1.0])
#: Left shoulder relative to the hip in their frame, metres, written on export.
EXPORT_SHOULDER_FROM_HIP = np.array([-0.17, 0.45, 0.0])


def to_their_targets(upper: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """Our segment rotations ``(N, 3, 3)`` as the authors' 12 targets: forearm then upper arm, their
    frame, their 6-D layout, their left-arm bone axis (:data:`EXPORT_BONE_P`)."""
    theirs = lambda m: to_their_sixd(M.T @ m @ EXPORT_BONE_P.T)  # noqa: E731
    return np.concatenate([theirs(lower), theirs(upper)], axis=-1)


def read_csv(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The columns of one CSV file as float arrays; raises :class:`UserError` if any are missing."""
    path = Path(path)
    try:
        with open(path, newline="") as stream:
            reader = csv.reader(stream)
            header = next(reader, None)
            rows = [row for row in reader if row]
    except OSError as error:
        raise UserError(f"cannot read {path}: {error.strerror or error}") from None
    except (UnicodeDecodeError, csv.Error) as error:  # bytes that are not text, a NUL, a broken quote
        raise UserError(f"{path}: not a CSV text file ({one_line(error)})") from None
    if header is None:
        raise UserError(f"{path}: empty file, expected the seed authors' CSV columns")
    header = [name.strip() for name in header]
    missing = [name for name in COLUMNS if name not in header]
    if missing:
        raise UserError(f"{path}: not in the seed authors' format, missing columns {', '.join(missing[:6])}")
    for number, row in enumerate(rows, 1):
        if len(row) != len(header):
            raise UserError(
                f"{path}: data row {number} has {len(row)} values, the header {len(header)}: the file is cut short or garbled"
            )
    try:
        table = np.array(rows, dtype=np.float64)
    except ValueError:
        raise UserError(f"{path}: a value is not a number") from None
    if table.ndim != 2 or len(table) == 0:
        raise UserError(f"{path}: no data rows")
    return {name: table[:, header.index(name)] for name in COLUMNS}


def import_csv(path: str | os.PathLike, subject: int = 0) -> PoseDataset:
    """One CSV file as a recording of one subject, converted to our frames."""
    columns = read_csv(path)
    block = lambda prefix, names: np.stack([columns[prefix + n] for n in names], axis=-1)  # noqa: E731
    shoulder = block("gt_uarm_orig_cal_", _XYZ)
    elbow_t = block("gt_larm_orig_cal_", _XYZ) - shoulder
    wrist_t = block("gt_hand_orig_cal_", _XYZ) - shoulder
    upper_t = from_their_sixd(block("gt_uarm_6drr_cal_", "123456"))
    lower_t = from_their_sixd(block("gt_larm_6drr_cal_", "123456"))
    upper = M @ upper_t @ _bone_permutation(upper_t, elbow_t)
    lower = M @ lower_t @ _bone_permutation(lower_t, wrist_t - elbow_t)
    watch = M @ from_their_sixd(block("sw_6drr_cal_", "123456")) @ S
    features = np.concatenate(
        [
            columns["sw_dt"][:, None],
            block("sw_gyro_", _XYZ),
            block("sw_lvel_", _XYZ),
            block("sw_lacc_", _XYZ),
            block("sw_grav_", _XYZ),
            matrix_to_sixd(watch),
            columns["sw_pres_cal"][:, None],
        ],
        axis=1,
    )
    upper_len = float(np.median(np.linalg.norm(elbow_t, axis=1)))
    lower_len = float(np.median(np.linalg.norm(wrist_t - elbow_t, axis=1)))
    lengths = np.broadcast_to([upper_len, lower_len], (len(features), 2))
    return PoseDataset.from_recording(np.concatenate([features, lengths], axis=1), upper, lower, upper_len, lower_len, subject)


def import_csv_files(paths: list[str | os.PathLike]) -> PoseDataset:
    """CSV files and directories of them (``*.csv``), one subject id per file, in sorted order."""
    files: list[Path] = []
    for path in map(Path, paths):
        if path.is_dir():
            files.extend(sorted(path.glob("*.csv")))
        elif path.is_file():
            files.append(path)
        else:
            raise UserError(f"{path}: no such file or directory")
    if not files:
        raise UserError("no CSV files found in " + ", ".join(map(str, paths)))
    return PoseDataset.concatenate(import_csv(f, subject=i) for i, f in enumerate(files))


def export_csv(data: PoseDataset, directory: str | os.PathLike) -> list[Path]:
    """Write each recording of ``data`` as one CSV file in the authors' format; return the paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for number, (start, stop) in enumerate(data.recording_bounds()):
        rows = slice(start, stop)
        path = directory / f"subject{int(data.subject[start])}_recording{number}.csv"
        _write_recording(path, data, rows)
        paths.append(path)
    return paths


def _write_recording(path: Path, data: PoseDataset, rows: slice) -> None:
    features = data.features[rows].astype(np.float64)
    upper, lower = data.upper[rows].astype(np.float64), data.lower[rows].astype(np.float64)
    elbow, wrist = (p[rows] for p in data.positions())
    dt = features[:, 0]
    clock = np.cumsum(dt) - dt[0]
    watch_t = M.T @ sixd_to_matrix(features[:, 13:19]) @ S.T
    shoulder = np.broadcast_to(EXPORT_SHOULDER_FROM_HIP, elbow.shape)
    table = np.concatenate(
        [
            dt[:, None],
            np.stack([clock // 3600 % 24, clock // 60 % 60, np.floor(clock % 60), np.round(clock % 1 * 1e9)], axis=1),
            features[:, 1:13],
            to_their_sixd(watch_t),
            features[:, 19:20],
            to_their_targets(upper, lower),
            wrist @ M + shoulder,  # rows: (M.T @ v).T == v @ M
            elbow @ M + shoulder,
            shoulder,
        ],
        axis=1,
    )
    with atomic_path(path) as partial, open(partial, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(COLUMNS)
        writer.writerows([f"{v:.9g}" for v in row] for row in table)


def _bone_permutation(rotations: np.ndarray, bones: np.ndarray) -> np.ndarray:
    """The signed permutation ``P`` (det -1) whose first column is the segments' bone axis."""
    local = np.einsum("nji,nj->ni", rotations, bones)  # R^T b: the bone in segment coordinates
    mean = local.mean(axis=0)
    axis = int(np.argmax(np.abs(mean)))
    sign = np.sign(mean[axis])
    others = [k for k in range(3) if k != axis]
    p = np.zeros((3, 3))
    p[axis, 0] = sign
    p[others[0], 1] = 1.0
    p[others[1], 2] = 1.0
    if np.linalg.det(p) > 0:
        p[:, 2] *= -1
    return p
