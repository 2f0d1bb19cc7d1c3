"""The seed paper's comparison (Fig. 4 and 6): feed-forward vs LSTM on all four prediction targets.

    .venv/bin/python experiments/pose_comparison.py [--subjects N] [--minutes M]

Every model is trained on the same virtual training subjects with the same time budget and
early stopping on the same validation subjects, then evaluated (MC dropout, 30 samples) on the
same held-out subjects doing natural motion. The feed-forward network is the paper's (five SELU
layers of 128, one datagram); the LSTM is the windowed one (windows of 8 datagrams with their
time deltas, the default model's architecture); the stateful LSTM variant is added as a last row. Writes
``experiments/results/pose_comparison.{json,md,png}``: mean, median and RMSE of the combined
error, and wrist and elbow separately. Whatever ranking comes out is reported as it is.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from watchdemo.pose.evaluation import evaluate
from watchdemo.pose.inference import PosePredictor
from watchdemo.pose.models import PoseModelConfig
from watchdemo.pose.synthetic import SyntheticSpec, subject_seeds, synthetic_dataset
from watchdemo.pose.targets import TARGETS
from watchdemo.pose.training import TrainingConfig, train_pose_model

RESULTS = Path(__file__).resolve().parent / "results"


def candidates() -> list[tuple[str, PoseModelConfig]]:
    models = [(f"ff/{t}", PoseModelConfig.paper_ff(t)) for t in TARGETS]
    models += [(f"lstm/{t}", PoseModelConfig(target=t)) for t in TARGETS]
    models.append(("lstm-stateful/sixd", PoseModelConfig(stateful=True)))
    return models


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--subjects", type=int, default=60)
    parser.add_argument("--val-subjects", type=int, default=8)
    parser.add_argument("--eval-subjects", type=int, default=10)
    parser.add_argument("--minutes", type=float, default=3.0, help="training budget per model")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    train = synthetic_dataset(subject_seeds("train", args.subjects), SyntheticSpec())
    val = synthetic_dataset(subject_seeds("val", args.val_subjects), SyntheticSpec())
    test = synthetic_dataset(subject_seeds("eval", args.eval_subjects, seed=1), SyntheticSpec(shelf_goals=0))
    training = TrainingConfig(rows_per_epoch=100_000, max_minutes=args.minutes, batch_size=512, chunks_per_batch=16)
    rows = {}
    for name, config in candidates():
        result = train_pose_model(config, train, val, training)
        overall = evaluate(PosePredictor(result.model), test, mc_samples=30)["overall"]
        rows[name] = {**overall, "epochs": len(result.history), "best_epoch": result.best_epoch}
        print(name, json.dumps(overall), flush=True)

    RESULTS.mkdir(parents=True, exist_ok=True)
    settings = {**vars(args), "training_rows": len(train), "test_rows": int(test.scored.sum())}
    (RESULTS / "pose_comparison.json").write_text(json.dumps({"settings": settings, "models": rows}, indent=1))
    (RESULTS / "pose_comparison.md").write_text(table(rows, settings))
    figure(rows, RESULTS / "pose_comparison.png")
    print(table(rows, settings))


def table(rows: dict, settings: dict) -> str:
    lines = [
        f"Held-out virtual subjects doing natural motion ({settings['test_rows']} predictions); errors in cm.",
        "",
        "| model | combined mean | combined median | combined RMSE | wrist mean | elbow mean | wrist median | elbow median |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, r in sorted(rows.items(), key=lambda item: item[1]["combined_mean_cm"]):
        lines.append(
            f"| {name} | {r['combined_mean_cm']:.2f} | {r['combined_median_cm']:.2f} | {r['combined_rmse_cm']:.2f} | "
            f"{r['wrist_mean_cm']:.2f} | {r['elbow_mean_cm']:.2f} | {r['wrist_median_cm']:.2f} | {r['elbow_median_cm']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def figure(rows: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = list(rows)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4), constrained_layout=True)
    x = np.arange(len(names))
    for offset, (key, label) in zip((-0.25, 0, 0.25), (("combined_mean_cm", "mean"), ("combined_median_cm", "median"), ("combined_rmse_cm", "RMSE"))):
        axes[0].bar(x + offset, [rows[n][key] for n in names], width=0.25, label=label)
    axes[0].set_title("combined wrist + elbow error (paper Fig. 4)")
    for offset, (key, label) in zip((-0.2, 0.2), (("wrist_mean_cm", "wrist"), ("elbow_mean_cm", "elbow"))):
        axes[1].bar(x + offset, [rows[n][key] for n in names], width=0.4, label=label)
    axes[1].set_title("mean wrist and elbow error (paper Fig. 6)")
    for ax in axes:
        ax.set_xticks(x, names, rotation=45, ha="right")
        ax.set_ylabel("error [cm]")
        ax.legend(loc="lower right")
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
