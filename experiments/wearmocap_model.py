"""The seed authors' real-data model on the virtual people: how real do they look to it?

    .venv/bin/python experiments/wearmocap_model.py [--subjects 8] [--seconds 60] [--seed 9]

Held-out virtual subjects (``eval`` draw ``--seed``, which nothing was tuned on) do natural motion
in the reaching style (``natural``) and in the style of the authors' recorded postures
(``recorded``, :mod:`watchdemo.sim.postures`) and, apart, reach-and-place demos. For the authors' model (``--model wearmocap-2023-12``), the
shipped model and a constant guess (every row at the mean true pose), against the truth: combined,
wrist and elbow error, and the forearm's and upper arm's direction error. Writes
``experiments/results/wearmocap_model.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from watchdemo.pose.inference import PosePredictor
from watchdemo.pose.synthetic import SyntheticSpec, subject_seeds, synthetic_dataset

ROOT = Path(__file__).resolve().parents[1]


def direction_error_deg(estimate: np.ndarray, truth: np.ndarray) -> float:
    a, b = (v / np.linalg.norm(v, axis=1, keepdims=True) for v in (estimate, truth))
    return float(np.median(np.degrees(np.arccos(np.clip((a * b).sum(axis=1), -1.0, 1.0)))))


def figures(elbow, wrist, elbow_true, wrist_true) -> dict[str, float]:
    wrist_cm = 100 * np.linalg.norm(wrist - wrist_true, axis=1)
    elbow_cm = 100 * np.linalg.norm(elbow - elbow_true, axis=1)
    return {
        "combined_mean_cm": float((wrist_cm + elbow_cm).mean() / 2),
        "wrist_mean_cm": float(wrist_cm.mean()),
        "elbow_mean_cm": float(elbow_cm.mean()),
        "forearm_direction_median_deg": direction_error_deg(wrist - elbow, wrist_true - elbow_true),
        "upper_arm_direction_median_deg": direction_error_deg(elbow, elbow_true),
        "upper_arm_elevation_mean_deg": float(np.degrees(np.arcsin(elbow[:, 2] / np.linalg.norm(elbow, axis=1))).mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--subjects", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=9)
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "wearmocap_model.json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    started = time.monotonic()
    seeds = subject_seeds("eval", args.subjects, seed=args.seed)
    models = {"wearmocap-2023-12": PosePredictor.load("wearmocap-2023-12"), "shipped": PosePredictor.load()}
    result = {"command": f"experiments/wearmocap_model.py --subjects {args.subjects} --seconds {args.seconds:g} --seed {args.seed}"}
    motions = {
        "natural": SyntheticSpec(args.seconds, 0),
        "recorded": SyntheticSpec(args.seconds, 0, styles=("recorded",)),
        "demos": SyntheticSpec(0, 6),
    }
    for motion, spec in motions.items():
        data = synthetic_dataset(seeds, spec, progress=False)
        elbow_true, wrist_true = (p[data.scored] for p in data.positions())
        rows = np.flatnonzero(data.scored)
        result[motion] = {}
        for name, model in models.items():
            pose = model.predict_rows(data.features, data.sequence_start, data.upper_len, data.lower_len, 0, rows=rows)
            result[motion][name] = figures(pose.elbow_mean, pose.wrist_mean, elbow_true, wrist_true)
        constant = [np.broadcast_to(p.mean(axis=0), p.shape) for p in (elbow_true, wrist_true)]
        result[motion]["constant"] = figures(*constant, elbow_true, wrist_true)
        result[motion]["true_upper_arm_elevation_mean_deg"] = figures(elbow_true, wrist_true, elbow_true, wrist_true)[
            "upper_arm_elevation_mean_deg"
        ]
        for name, entry in result[motion].items():
            if isinstance(entry, dict):
                print(f"{motion:9s} {name:18s} combined {entry['combined_mean_cm']:5.1f} cm (wrist {entry['wrist_mean_cm']:.1f}, "
                      f"elbow {entry['elbow_mean_cm']:.1f}); forearm {entry['forearm_direction_median_deg']:.0f} deg, "
                      f"upper arm {entry['upper_arm_direction_median_deg']:.0f} deg off; upper arm at "
                      f"{entry['upper_arm_elevation_mean_deg']:.0f} deg")
    result["seconds"] = round(time.monotonic() - started, 1)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
