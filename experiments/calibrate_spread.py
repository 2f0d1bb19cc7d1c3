"""Fit the shipped model's spread scale on validation subjects, so that its uncertainty means something.

    .venv/bin/python experiments/calibrate_spread.py [--subjects 12] [--model PATH] [--write]

The MC-dropout spread of the wrist is too narrow: its 90% region holds the truth far less often than
90% of the time. A split-conformal fix: on ``val`` subjects (never seen in training, nor used in any
figure), the squared Mahalanobis distances ``z2`` of the true wrist under the per-axis spread; the
factor ``k = sqrt(quantile_90(z2) / chi2_3(0.9))`` makes the 90% region hold 90% of them.
``--write`` stores ``k`` in the model file (metadata ``spread_scale``), which inference applies to
every spread. Held-out ``eval`` subjects, another draw, then say whether it holds:
``watchdemo pose eval --json`` reports ``coverage_50``, ``coverage_90``, ``nll`` and
``spread_error_correlation``. Writes ``experiments/results/calibrate_spread.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from scipy.stats import chi2

from watchdemo.pose.evaluation import evaluate, wrist_z2
from watchdemo.pose.inference import PosePredictor
from watchdemo.pose.models import PoseModel
from watchdemo.pose.synthetic import SyntheticSpec, subject_seeds, synthetic_dataset

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "watchdemo" / "pose" / "default_model.pt"
UNCERTAINTY_KEYS = ("coverage_50", "coverage_90", "nll", "spread_error_correlation", "wrist_spread_mean_cm", "combined_mean_cm")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--subjects", type=int, default=12)
    parser.add_argument("--model", type=Path, default=DEFAULT)
    parser.add_argument("--mc-samples", type=int, default=30)
    parser.add_argument("--write", action="store_true", help="store the fitted scale in the model file")
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "calibrate_spread.json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    model, metadata = PoseModel.load(args.model)
    raw = PosePredictor(model, {**metadata, "spread_scale": 1.0})
    spec = SyntheticSpec(random_seconds=60, shelf_goals=6)
    val = synthetic_dataset(subject_seeds("val", args.subjects), spec, progress=False)
    scale = float(np.sqrt(np.quantile(wrist_z2(raw, val, args.mc_samples), 0.9) / chi2.ppf(0.9, 3)))
    test = synthetic_dataset(subject_seeds("eval", args.subjects, seed=4), spec, progress=False)
    fitted = PosePredictor(model, {**metadata, "spread_scale": scale})
    result = {
        "command": f"experiments/calibrate_spread.py --subjects {args.subjects}" + (" --write" if args.write else ""),
        "fitted_on": "val subjects " + ", ".join(map(str, subject_seeds("val", args.subjects)[[0, -1]])),
        "held_out": "eval subjects, draw 4",
        "spread_scale": scale,
    }
    for name, predictor in (("raw", raw), ("calibrated", fitted)):
        overall = evaluate(predictor, test, args.mc_samples)["overall"]
        result[name] = {key: overall[key] for key in UNCERTAINTY_KEYS}
        print(f"{name:10s} " + ", ".join(f"{key} {overall[key]:.3f}" for key in UNCERTAINTY_KEYS))
    print(f"spread scale {scale:.2f} (fitted on {args.subjects} validation subjects)")
    if args.write:
        model.save(args.model, {**metadata, "spread_scale": round(scale, 4)})
        print(f"wrote spread_scale into {args.model}")
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
