"""Arm pose across motion styles: held-out subjects of every style, and leave-one-style-out.

    .venv/bin/python experiments/motion_styles.py [MODEL.pt ...] [--subjects 12] [--seconds 90] [--seed 0]

Each pose model (the shipped one, the authors' real-data model ``wearmocap-2023-12``, and any model
files given, trained by ``experiments/train_default_pose.py --styles ...``) is evaluated on held-out
``eval`` subjects (draw ``--seed``) in every motion style (:data:`MOTION_STYLES`), and on their
reach-and-place demos. A model file's metadata says which styles it was trained on
(``train_styles``; a model file from before the styles was trained on ``reaching``) and on how many
subjects. A cell whose style the model never saw in training is leave-one-style-out and is marked
so. Writes ``experiments/results/motion_styles.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from watchdemo.pose.evaluation import evaluate
from watchdemo.pose.inference import PosePredictor
from watchdemo.pose.synthetic import SyntheticSpec, subject_seeds, synthetic_dataset
from watchdemo.sim.virtual_session import MOTION_STYLES

ROOT = Path(__file__).resolve().parents[1]
#: The authors' model, by the name ``--model`` takes (trained on real people, none of our styles).
AUTHORS = "wearmocap-2023-12"


def trained_styles(predictor, name: str) -> list[str]:
    if name == AUTHORS:
        return []
    return list(predictor.metadata.get("train_styles", ["reaching"]))


def training_subjects(predictor) -> int | None:
    """How many virtual subjects the model was trained on (None: not trained on virtual subjects)."""
    seeds = predictor.metadata.get("train_subject_seeds")
    return seeds[1] - seeds[0] + 1 if seeds else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("models", nargs="*", type=Path, help="pose model files beside the shipped one")
    parser.add_argument("--subjects", type=int, default=12)
    parser.add_argument("--seconds", type=float, default=90.0)
    parser.add_argument("--seed", type=int, default=0, help="which eval draw of virtual subjects (default: 0)")
    parser.add_argument("--mc-samples", type=int, default=30)
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "motion_styles.json")
    args = parser.parse_args()
    torch.set_num_threads(1)

    seeds = subject_seeds("eval", args.subjects, seed=args.seed)
    tests = {style: SyntheticSpec(args.seconds, 0, styles=(style,)) for style in MOTION_STYLES}
    tests["demos"] = SyntheticSpec(0, 6)
    data = {name: synthetic_dataset(seeds, spec, progress=False) for name, spec in tests.items()}
    models = {"shipped": PosePredictor.load(), AUTHORS: PosePredictor.load(AUTHORS)}
    models.update({str(path): PosePredictor.load(path) for path in args.models})
    rows = []
    for name, predictor in models.items():
        styles = trained_styles(predictor, name)
        row = {"model": name, "trained_on": styles, "subjects": training_subjects(predictor), "cells": {}}
        for test, dataset in data.items():
            overall = evaluate(predictor, dataset, mc_samples=args.mc_samples)["overall"]
            row["cells"][test] = {
                "combined_mean_cm": overall["combined_mean_cm"],
                "coverage_90": overall.get("coverage_90"),
                "spread_error_correlation": overall.get("spread_error_correlation"),
                "left_out": test in MOTION_STYLES and test not in styles and name != AUTHORS,
            }
            print(f"{name:28s} on {test:9s}: {overall['combined_mean_cm']:5.2f} cm"
                  + (" (left out)" if row["cells"][test]["left_out"] else ""))
        rows.append(row)

    columns = list(data)
    lines = ["| model | trained on | subjects | " + " | ".join(columns) + " |", "|---|---|---|" + "---|" * len(columns)]
    for row in rows:
        cells = [f"{row['cells'][c]['combined_mean_cm']:.1f}" + ("*" if row["cells"][c]["left_out"] else "") for c in columns]
        trained = ", ".join(row["trained_on"]) or "the authors' recordings"
        lines.append(f"| `{Path(row['model']).name}` | {trained} | {row['subjects'] or '-'} | " + " | ".join(cells) + " |")
    command = (f"experiments/motion_styles.py {' '.join(str(p) for p in args.models)} --subjects {args.subjects} "
               f"--seconds {args.seconds:g} --seed {args.seed}")
    table = "\n".join(lines)
    note = ("Combined wrist+elbow error, cm, on held-out subjects (eval draw "
            f"{args.seed}); * marks a style the model was not trained on (leave-one-style-out).")
    print(table)
    args.out.write_text(json.dumps({"command": command, "subjects": seeds.tolist(), "rows": rows}, indent=1) + "\n")
    args.out.with_suffix(".md").write_text(f"`{command}`\n\n{note}\n\n{table}\n")
    print(f"wrote {args.out} and {args.out.with_suffix('.md').name}")


if __name__ == "__main__":
    main()
