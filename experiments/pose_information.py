"""How much of the pose error is the barometer's? Train the same network with a perfect one.

    .venv/bin/python experiments/pose_information.py [--subjects N] [--minutes M]

The watch's orientation pins the forearm's direction; where the elbow is then depends on how high
the hand is, which only the barometer tells (0.12 hPa per metre, against per-datagram noise and
drift of about 0.01 hPa). This trains the paper's feed-forward network twice on the same virtual
subjects, once with the relative pressure as the watch measures it and once with a noise-free one
computed from the true wrist height, and evaluates both on the same held-out subjects. The gap is
the part of the error that better pressure (or a longer memory that filters it) could remove.
Writes ``experiments/results/pose_information.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import torch

from watchdemo.pose.dataset import PoseDataset
from watchdemo.pose.evaluation import evaluate
from watchdemo.pose.features import WATCH_FEATURES
from watchdemo.pose.inference import PosePredictor
from watchdemo.pose.models import PoseModelConfig
from watchdemo.pose.synthetic import SyntheticSpec, subject_seeds, synthetic_dataset
from watchdemo.pose.training import TrainingConfig, train_pose_model

RESULTS = Path(__file__).resolve().parent / "results" / "pose_information.json"
HPA_PER_M = 0.12


def with_perfect_barometer(data: PoseDataset) -> PoseDataset:
    """A copy whose relative-pressure column is the true wrist height in hPa, without noise or drift."""
    features = data.features.copy()
    _, wrist = data.positions()
    features[:, WATCH_FEATURES.index("rel_pressure")] = -HPA_PER_M * wrist[:, 2]
    return dataclasses.replace(data, features=features)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--subjects", type=int, default=50)
    parser.add_argument("--minutes", type=float, default=2.5)
    args = parser.parse_args()
    torch.set_num_threads(1)
    train = synthetic_dataset(subject_seeds("train", args.subjects), SyntheticSpec())
    val = synthetic_dataset(subject_seeds("val", 8), SyntheticSpec())
    test = synthetic_dataset(subject_seeds("eval", 10, seed=1), SyntheticSpec(shelf_goals=0))
    training = TrainingConfig(rows_per_epoch=100_000, max_minutes=args.minutes, batch_size=512)
    report = {"settings": vars(args)}
    for name, convert in (("watch barometer", lambda d: d), ("perfect barometer", with_perfect_barometer)):
        result = train_pose_model(PoseModelConfig.paper_ff("sixd"), convert(train), convert(val), training)
        report[name] = evaluate(PosePredictor(result.model), convert(test), mc_samples=30)["overall"]
        print(name, json.dumps(report[name]), flush=True)
    RESULTS.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
