"""Calibrated spread of the MC-dropout samples: one scalar factor, or a locally adaptive one.

The raw MC-dropout spread is too narrow and follows the wrist error only loosely (Pearson 0.2 on
held-out subjects). Inference widens the samples of each estimate about their mean by a factor:

- *scalar*: the same ``scale`` everywhere (metadata ``spread_scale``), fitted split-conformally so
  that the 90% region holds the truth 90% of the time. The spread then follows the error no better.
- *adaptive* (normalised conformal prediction): a small log-linear *difficulty* model
  ``g(x) = exp(bias + weights . (x - mean) / std)`` predicts the wrist error (metres) from what
  inference knows per estimate (:func:`difficulty_features`: the pose and its raw spread, what the
  watch measures now, whether the estimated wrist moves as the watch does
  (:mod:`watchdemo.pose.motion_check`) and the LSTM's state), and the wrist spread is set to
  ``scale * g(x)``, the per-estimate factor being ``scale * g(x) / raw wrist spread``. ``g`` is
  fitted on one set of validation subjects (:func:`fit_difficulty`), ``scale`` on another
  (:func:`conformal_scale`); ``experiments/calibrate_spread.py`` does both and reports them on
  held-out eval subjects.

Both live in the model file's metadata as plain numbers (``spread_model``), so a model file stays
loadable with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.stats import chi2

from watchdemo.pose.features import WATCH_FEATURES, feature_block
from watchdemo.pose.motion_check import MOTION_FEATURES

#: Floor of a standard deviation before its logarithm (metres): a deterministic pass has none.
_LOG_FLOOR_M = 1e-4
#: Coverage the conformal scale is fitted for.
TARGET_COVERAGE = 0.9

_GYRO, _LVEL, _LACC, _GRAV, _ROT6D = (feature_block(name) for name in ("gyro", "lvel", "lacc", "grav", "rot6d"))
_PRESSURE = WATCH_FEATURES.index("rel_pressure")
_GRAVITY_MS2 = 9.81

#: Inputs of the difficulty model that describe the estimate and the watch now (see
#: :func:`difficulty_features`); the motion check's and the trunk's follow them.
POSE_FEATURES: tuple[str, ...] = (
    "log_wrist_spread",
    "log_elbow_spread",
    *(f"log_wrist_std_{a}" for a in "xyz"),
    *(f"log_elbow_std_{a}" for a in "xyz"),
    *(f"wrist_{a}" for a in "xyz"),
    *(f"elbow_{a}" for a in "xyz"),
    "reach",
    "cos_elbow_angle",
    *(f"grav_{a}" for a in "xyz"),
    *(f"rot6d_{i}" for i in range(1, 7)),
    "log1p_gyro",
    "log1p_lvel",
    "log1p_lacc",
    "multimodal",
    "rel_pressure",
    "upper_arm_m",
    "lower_arm_m",
)


def difficulty_feature_names(trunk_width: int) -> tuple[str, ...]:
    """Names of the difficulty model's inputs, in order, for a network whose trunk gives
    ``trunk_width`` numbers per estimate."""
    return POSE_FEATURES + MOTION_FEATURES + tuple(f"trunk_{i}" for i in range(trunk_width))


def difficulty_features(
    inputs: np.ndarray, upper_len: np.ndarray, lower_len: np.ndarray, raw, motion: np.ndarray, trunk: np.ndarray
) -> np.ndarray:
    """What inference knows about each of ``B`` estimates, ``(B, len(difficulty_feature_names(W)))``.

    ``inputs`` are the model's feature rows at the estimates (``(B, >= 20)``), ``upper_len`` and
    ``lower_len`` the arm lengths ``(B,)``, ``raw`` the uncalibrated MC summary (a
    :class:`~watchdemo.pose.inference.PoseResult`), ``motion`` the motion check
    (:func:`~watchdemo.pose.motion_check.motion_features`, ``(B, 27)``) and ``trunk`` the network's
    deterministic trunk output ``(B, W)`` (the LSTM's last hidden state). Posture: wrist and elbow
    positions (body frame, origin at the shoulder), reach and the elbow's bend; the watch: its
    gravity direction and calibrated orientation, how fast it turns and moves now; the spread of
    the samples itself; then the motion check and the trunk as they are.
    """
    wrist_std, elbow_std = np.maximum(raw.wrist_std, _LOG_FLOOR_M), np.maximum(raw.elbow_std, _LOG_FLOOR_M)
    forearm = raw.wrist_mean - raw.elbow_mean
    bend = (raw.elbow_mean * forearm).sum(axis=1) / np.maximum(
        np.linalg.norm(raw.elbow_mean, axis=1) * np.linalg.norm(forearm, axis=1), 1e-9
    )
    magnitude = lambda block: np.log1p(np.linalg.norm(inputs[:, block], axis=1))[:, None]  # noqa: E731
    return np.concatenate(
        [
            np.log(np.linalg.norm(wrist_std, axis=1))[:, None],
            np.log(np.linalg.norm(elbow_std, axis=1))[:, None],
            np.log(wrist_std),
            np.log(elbow_std),
            raw.wrist_mean,
            raw.elbow_mean,
            np.linalg.norm(raw.wrist_mean, axis=1)[:, None],
            bend[:, None],
            inputs[:, _GRAV] / _GRAVITY_MS2,
            inputs[:, _ROT6D],
            magnitude(_GYRO),
            magnitude(_LVEL),
            magnitude(_LACC),
            np.asarray(raw.multimodal, dtype=np.float64)[:, None],
            inputs[:, _PRESSURE, None],
            np.asarray(upper_len, dtype=np.float64)[:, None],
            np.asarray(lower_len, dtype=np.float64)[:, None],
            np.asarray(motion, dtype=np.float64),
            np.asarray(trunk, dtype=np.float64),
        ],
        axis=1,
    )


@dataclasses.dataclass(frozen=True)
class Difficulty:
    """A log-linear model of the wrist error (metres): ``exp(bias + weights . (x - mean) / std)``."""

    mean: np.ndarray
    std: np.ndarray
    weights: np.ndarray
    bias: float
    features: tuple[str, ...]  #: names of the inputs (:func:`difficulty_feature_names`)

    def expected_error(self, features: np.ndarray) -> np.ndarray:
        """Predicted wrist error ``(B,)`` (metres) of difficulty features ``(B, F)``."""
        return np.exp(self.bias + ((features - self.mean) / self.std) @ self.weights)


@dataclasses.dataclass(frozen=True)
class SpreadModel:
    """How inference widens the MC samples: ``scale`` alone, or ``scale * g(x)`` (module docstring)."""

    scale: float = 1.0
    difficulty: Difficulty | None = None

    @property
    def needs_context(self) -> bool:
        """Whether :meth:`factor` needs the motion check and the trunk (only an adaptive spread does)."""
        return self.difficulty is not None

    def factor(self, inputs, upper_len, lower_len, raw, motion=None, trunk=None) -> np.ndarray:
        """Per-estimate factor ``(B,)`` on the raw samples' deviations from their mean (arguments as
        for :func:`difficulty_features`; ``motion`` and ``trunk`` only where :attr:`needs_context`)."""
        if self.difficulty is None:
            return np.full(len(raw.wrist_mean), self.scale)
        features = difficulty_features(inputs, upper_len, lower_len, raw, motion, trunk)
        raw_spread = np.maximum(np.linalg.norm(raw.wrist_std, axis=1), _LOG_FLOOR_M)
        return self.scale * self.difficulty.expected_error(features) / raw_spread

    def to_metadata(self) -> dict:
        """Plain JSON values for a model file's metadata key ``spread_model``."""
        record: dict = {"scale": float(self.scale)}
        if self.difficulty is not None:
            d = self.difficulty
            record["difficulty"] = {
                "features": list(d.features),
                "mean": d.mean.tolist(),
                "std": d.std.tolist(),
                "weights": d.weights.tolist(),
                "bias": float(d.bias),
            }
        return record

    @classmethod
    def from_metadata(cls, metadata: dict, trunk_width: int) -> SpreadModel:
        """The spread model of a model file's metadata: ``spread_model`` if there, else the scalar
        ``spread_scale`` of older files, else no widening. ``trunk_width`` is the network's (an
        adaptive spread takes its trunk output as inputs)."""
        record = metadata.get("spread_model")
        if record is None:
            return cls(float(metadata.get("spread_scale", 1.0)))
        difficulty = record.get("difficulty")
        if difficulty is None:
            return cls(float(record["scale"]))
        names = difficulty_feature_names(trunk_width)
        if tuple(difficulty["features"]) != names:
            raise ValueError(
                "the spread model was fitted on other difficulty features than this version computes; "
                "refit it with experiments/calibrate_spread.py --model FILE --write"
            )
        arrays = {key: np.asarray(difficulty[key], dtype=np.float64) for key in ("mean", "std", "weights")}
        return cls(float(record["scale"]), Difficulty(bias=float(difficulty["bias"]), features=names, **arrays))


#: Ridge penalty of the difficulty fit, on standardised features: keeps collinear ones (the
#: per-axis spreads and their norm) from trading huge opposite weights.
DIFFICULTY_RIDGE = 1e-3
#: Iterations of the difficulty fit (it converges in under 10 on validation subjects).
DIFFICULTY_ITERATIONS = 25


def fit_difficulty(features: np.ndarray, error: np.ndarray, names: tuple[str, ...]) -> Difficulty:
    """Log-linear model of ``error`` (metres, ``(N,)``) from difficulty features ``(N, F)`` named ``names``.

    Gamma regression with a log link (the maximum-likelihood ``g`` when the error scatters about
    ``g(x)`` in proportion to it), fitted by iteratively reweighted least squares, whose weights are
    all one for this family: each step is a ridge least-squares fit of ``eta + (error - g) / g``.
    ``g`` estimates the mean error, which is what the spread-error correlation asks the spread to follow.
    """
    features, error = np.asarray(features, dtype=np.float64), np.asarray(error, dtype=np.float64)
    if features.shape[1] != len(names):
        raise ValueError(f"{features.shape[1]} difficulty features but {len(names)} names")
    mean = features.mean(axis=0)
    std = features.std(axis=0)
    std = np.where(std < 1e-9, 1.0, std)
    design = np.concatenate([np.ones((len(features), 1)), (features - mean) / std], axis=1)
    ridge = DIFFICULTY_RIDGE * len(features) * np.diag([0.0] + [1.0] * features.shape[1])
    gram = design.T @ design + ridge
    coefficients = np.zeros(design.shape[1])
    coefficients[0] = np.log(error.mean())
    for _ in range(DIFFICULTY_ITERATIONS):
        eta = design @ coefficients
        working = eta + error * np.exp(-eta) - 1.0
        coefficients = np.linalg.solve(gram, design.T @ working)
    return Difficulty(mean=mean, std=std, weights=coefficients[1:], bias=float(coefficients[0]), features=tuple(names))


def conformal_scale(z2: np.ndarray, coverage: float = TARGET_COVERAGE) -> float:
    """Split-conformal factor on a spread under which the truths' squared Mahalanobis distances
    are ``z2`` (3-D): ``sqrt(quantile(z2) / chi2_3(coverage))`` makes that share of them fall in the
    ``coverage`` region."""
    return float(np.sqrt(np.quantile(z2, coverage) / chi2.ppf(coverage, 3)))
