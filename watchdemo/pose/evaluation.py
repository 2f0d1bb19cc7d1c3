"""Accuracy of a pose model against ground truth: wrist, elbow and combined errors in centimetres.

The combined error of a sample is the mean of its wrist and elbow errors (the seed paper's
definition, Section IV-A). Metrics are reported over all scored rows and per subject; with MC
dropout, also how wide the wrist samples spread and how well that spread follows the error.
"""

from __future__ import annotations

import os

import numpy as np

from watchdemo.core.files import atomic_path
from watchdemo.pose.dataset import PoseDataset
from watchdemo.pose.inference import PosePredictor


def error_summary(wrist_error_m: np.ndarray, elbow_error_m: np.ndarray) -> dict[str, float]:
    """Mean, median and RMSE of wrist, elbow and combined errors (cm), and the sample count."""
    wrist, elbow = 100 * np.asarray(wrist_error_m), 100 * np.asarray(elbow_error_m)
    combined = (wrist + elbow) / 2
    summary: dict[str, float] = {}
    for name, errors in (("wrist", wrist), ("elbow", elbow), ("combined", combined)):
        summary[f"{name}_mean_cm"] = float(errors.mean())
        summary[f"{name}_median_cm"] = float(np.median(errors))
        summary[f"{name}_rmse_cm"] = float(np.sqrt((errors**2).mean()))
    summary["n_samples"] = int(len(wrist))
    return summary


#: Floor of the per-axis spread in the uncertainty figures (a spread of zero would claim certainty).
MIN_STD_M = 1e-3


def dataset_errors(predictor: PosePredictor, data: PoseDataset, mc_samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Wrist and elbow errors (metres) of every scored row of ``data``."""
    wrist_error, elbow_error, _, _ = _scored_errors(predictor, data, mc_samples)
    return wrist_error, elbow_error


def wrist_z2(predictor: PosePredictor, data: PoseDataset, mc_samples: int) -> np.ndarray:
    """Squared Mahalanobis distance of the true wrist from the estimate, per scored row, under the
    per-axis spread of the MC samples (chi-squared with 3 degrees of freedom if the spread is right)."""
    return _scored_errors(predictor, data, mc_samples)[3]["z2"]


def uncertainty_summary(wrist_error: np.ndarray, wrist_spread: np.ndarray, z2: np.ndarray, log_std: np.ndarray) -> dict[str, float]:
    """How well the wrist spread describes the error: coverage of the 50% and 90% regions (should be
    0.5 and 0.9), the spread-error correlation over rows, and the Gaussian negative log-likelihood
    of the true wrist (nats, metres)."""
    from scipy.stats import chi2

    return {
        "coverage_50": float(np.mean(z2 <= chi2.ppf(0.5, 3))),
        "coverage_90": float(np.mean(z2 <= chi2.ppf(0.9, 3))),
        "spread_error_correlation": float(np.corrcoef(wrist_spread, wrist_error)[0, 1]),
        "nll": float(np.mean(0.5 * z2 + log_std + 1.5 * np.log(2 * np.pi))),
    }


def _scored_errors(predictor: PosePredictor, data: PoseDataset, mc_samples: int) -> tuple:
    """Wrist error, elbow error and wrist spread (metres) of every scored row of ``data``, and the
    wrist's ``z2`` and summed log spread (for :func:`uncertainty_summary`)."""
    rows = np.flatnonzero(data.scored)
    result = predictor.predict_rows(
        data.features,
        data.sequence_start,
        data.upper_len,
        data.lower_len,
        mc_samples=mc_samples,
        rows=rows,
    )
    elbow, wrist = data.positions()
    wrist_error = np.linalg.norm(result.wrist_mean - wrist[rows], axis=1)
    elbow_error = np.linalg.norm(result.elbow_mean - elbow[rows], axis=1)
    std = np.maximum(result.wrist_std, MIN_STD_M)
    gaussian = {"z2": (((result.wrist_mean - wrist[rows]) / std) ** 2).sum(axis=1), "log_std": np.log(std).sum(axis=1)}
    return wrist_error, elbow_error, result.wrist_spread, gaussian


def evaluate(predictor: PosePredictor, data: PoseDataset, mc_samples: int) -> dict:
    """Overall and per-subject error summaries, plus the raw errors for plotting.

    With ``mc_samples > 0`` the overall summary also has ``wrist_spread_mean_cm`` (root-mean-square
    distance of the wrist samples from their mean) and ``wrist_spread_error_correlation`` (Pearson,
    over rows: 0 means the spread says nothing about how far off the estimate is).
    """
    wrist_error, elbow_error, wrist_spread, gaussian = _scored_errors(predictor, data, mc_samples)
    subjects = data.subject[data.scored]
    per_subject = {
        int(s): error_summary(wrist_error[subjects == s], elbow_error[subjects == s]) for s in np.unique(subjects)
    }
    overall = error_summary(wrist_error, elbow_error)
    if mc_samples > 0 and len(wrist_error) > 1:
        overall["wrist_spread_mean_cm"] = float(100 * wrist_spread.mean())
        overall["wrist_spread_error_correlation"] = float(np.corrcoef(wrist_spread, wrist_error)[0, 1])
        overall.update(uncertainty_summary(wrist_error, wrist_spread, gaussian["z2"], gaussian["log_std"]))
    return {
        "overall": overall,
        "per_subject": per_subject,
        "wrist_error_m": wrist_error,
        "elbow_error_m": elbow_error,
    }


def plot_error_histogram(wrist_error_m: np.ndarray, elbow_error_m: np.ndarray, path: str | os.PathLike, title: str = "") -> None:
    """Histogram of wrist and elbow errors (cm), like the seed paper's Fig. 5, saved to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    wrist, elbow = 100 * np.asarray(wrist_error_m), 100 * np.asarray(elbow_error_m)
    top = float(np.percentile(np.concatenate([wrist, elbow]), 99.5))
    bins = np.linspace(0.0, max(top, 1.0), 60)
    fig, ax = plt.subplots(figsize=(6, 3.5), constrained_layout=True)
    ax.hist(wrist, bins=bins, alpha=0.6, label=f"wrist (mean {wrist.mean():.2f} cm)")
    ax.hist(elbow, bins=bins, alpha=0.6, label=f"elbow (mean {elbow.mean():.2f} cm)")
    ax.set_xlabel("position error [cm]")
    ax.set_ylabel("predictions")
    ax.set_title(title or f"pose error on {len(wrist)} held-out predictions")
    ax.legend()
    with atomic_path(path) as partial:
        fig.savefig(partial, dpi=120)
    plt.close(fig)
