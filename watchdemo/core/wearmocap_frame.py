"""The seed authors' frames and 6-D layout, the one place they are written down.

Their body frame is left-handed: X along the right arm in a T-pose, Y up, Z forward. Ours
(``docs/frames-and-files.md``) is right-handed: x forward, y left, z up. Their code re-expresses
Android's device frame with its y and z axes swapped. Their 6-D rotation layout reads the first two
columns of the matrix row by row. The virtual people's recorded style (:mod:`watchdemo.sim.postures`)
and the pose stage's CSV format and real-data model (:mod:`watchdemo.pose.wearmocap`,
:mod:`watchdemo.pose.wearmocap_model`) read and write through these.
"""

from __future__ import annotations

import numpy as np

from watchdemo.core.rotations import sixd_to_matrix

#: Their left-handed body axes (X right, Y up, Z forward) expressed in ours: columns of M.
M = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
#: Their re-expression of the watch's device frame: y and z swapped.
S = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


def to_their_sixd(m: np.ndarray) -> np.ndarray:
    """The authors' 6-D layout of rotation matrices ``(..., 3, 3)``: the first two columns read row by
    row, ``[r11, r12, r21, r22, r31, r32]`` (their ``rot_mat_1x9_to_six_drr_1x6``); ours reads them
    column by column (:func:`watchdemo.core.rotations.matrix_to_sixd`)."""
    m = np.asarray(m, dtype=float)
    return m[..., :, :2].reshape(*m.shape[:-2], 6)


def from_their_sixd(d: np.ndarray) -> np.ndarray:
    """Rotation matrices from the authors' 6-D layout (Gram-Schmidt, as :func:`to_their_sixd` reads)."""
    d = np.asarray(d, dtype=float)
    return sixd_to_matrix(d[..., [0, 2, 4, 1, 3, 5]])
