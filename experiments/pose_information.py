"""How much do the watch's signals tell about the arm? The pose error with better information.

    .venv/bin/python experiments/pose_information.py [--subjects N] [--minutes M]

The watch's orientation pins the forearm; the elbow then still has freedom. Even the full forearm
rotation leaves the elbow flexion open: that many arm poses share one forearm. Only the forearm's
twist against the upper arm (which the watch cannot see apart from the forearm's own roll) and
the hand's height (which only the barometer tells, against its noise and drift) take it away.

Two parts, evaluated on the same held-out subjects doing natural motion:

1. **Barometer**: the paper's feed-forward network trained on the watch's features, once with the
   relative pressure as the watch measures it and once with a noise-free one computed from the
   true wrist height.
2. **Oracles**: a network of the same shape trained on the *true* arm instead of the watch: the
   forearm's rotation alone, with the forearm twist, with the wrist height, and with both (plus
   the arm lengths each time). No watch can do better than the matching oracle; if even the
   oracle with rotation, twist and height misses the target, the target asks for more than a
   watch on one wrist can know about this arm's motion.

Writes ``experiments/results/pose_information.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch

from watchdemo.core.kinematics import JOINT_NAMES, joints_from_rotations
from watchdemo.pose.dataset import PoseDataset
from watchdemo.pose.evaluation import evaluate
from watchdemo.pose.features import WATCH_FEATURES
from watchdemo.pose.inference import PosePredictor
from watchdemo.pose.models import PoseModelConfig
from watchdemo.pose.synthetic import SyntheticSpec, subject_seeds, synthetic_dataset
from watchdemo.pose.training import TrainingConfig, train_pose_model

RESULTS = Path(__file__).resolve().parent / "results" / "pose_information.json"
HPA_PER_M = 0.12
ORACLES = {
    "forearm rotation": ("rotation",),
    "forearm rotation + twist": ("rotation", "twist"),
    "forearm rotation + wrist height": ("rotation", "height"),
    "forearm rotation + twist + wrist height": ("rotation", "twist", "height"),
}


def with_perfect_barometer(data: PoseDataset) -> PoseDataset:
    """A copy whose relative-pressure column is the true wrist height in hPa, without noise or drift."""
    features = data.features.copy()
    _, wrist = data.positions()
    features[:, WATCH_FEATURES.index("rel_pressure")] = -HPA_PER_M * wrist[:, 2]
    return dataclasses.replace(data, features=features)


def oracle_inputs(data: PoseDataset, parts: tuple[str, ...]) -> np.ndarray:
    """The true-arm inputs ``parts`` of each row, with the arm lengths."""
    twist = joints_from_rotations(data.upper, data.lower)[:, JOINT_NAMES.index("twist")]
    _, wrist = data.positions()
    columns = {
        "rotation": data.lower.reshape(-1, 9),
        "twist": np.stack([np.sin(twist), np.cos(twist)], axis=1),
        "height": wrist[:, 2:3],
    }
    return np.hstack([columns[p] for p in parts] + [np.stack([data.upper_len, data.lower_len], axis=1)])


def oracle_error(train: PoseDataset, test: PoseDataset, parts: tuple[str, ...], minutes: float) -> dict:
    """Train an oracle network for ``minutes`` and return its held-out errors (cm)."""
    def bone_directions(data: PoseDataset) -> np.ndarray:
        elbow, wrist = data.positions()
        return np.hstack([elbow / data.upper_len[:, None], (wrist - elbow) / data.lower_len[:, None]])

    inputs = torch.tensor(oracle_inputs(train, parts), dtype=torch.float32)
    targets = torch.tensor(bone_directions(train), dtype=torch.float32)
    mean, std = inputs.mean(0), inputs.std(0) + 1e-6
    layers: list[torch.nn.Module] = []
    width = inputs.shape[1]
    for _ in range(4):
        layers += [torch.nn.Linear(width, 256), torch.nn.SELU()]
        width = 256
    net = torch.nn.Sequential(*layers, torch.nn.Linear(width, 6))
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    generator = torch.Generator().manual_seed(0)
    deadline = time.monotonic() + 60.0 * minutes
    while time.monotonic() < deadline:
        batch = torch.randint(len(inputs), (1024,), generator=generator)
        loss = (net((inputs[batch] - mean) / std) - targets[batch]).abs().mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    with torch.no_grad():
        predicted = net((torch.tensor(oracle_inputs(test, parts), dtype=torch.float32) - mean) / std).numpy()
    upper_dir = predicted[:, :3] / np.linalg.norm(predicted[:, :3], axis=1, keepdims=True)
    lower_dir = predicted[:, 3:] / np.linalg.norm(predicted[:, 3:], axis=1, keepdims=True)
    elbow = upper_dir * test.upper_len[:, None]
    wrist = elbow + lower_dir * test.lower_len[:, None]
    true_elbow, true_wrist = test.positions()
    scored = test.scored
    wrist_cm = 100 * np.linalg.norm(wrist - true_wrist, axis=1)[scored]
    elbow_cm = 100 * np.linalg.norm(elbow - true_elbow, axis=1)[scored]
    return {
        "wrist_mean_cm": float(wrist_cm.mean()),
        "elbow_mean_cm": float(elbow_cm.mean()),
        "combined_mean_cm": float((wrist_cm.mean() + elbow_cm.mean()) / 2),
        "n_samples": int(scored.sum()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--subjects", type=int, default=50)
    parser.add_argument("--minutes", type=float, default=2.5, help="training time of each network")
    args = parser.parse_args()
    torch.set_num_threads(1)
    train = synthetic_dataset(subject_seeds("train", args.subjects), SyntheticSpec())
    val = synthetic_dataset(subject_seeds("val", 8), SyntheticSpec())
    test = synthetic_dataset(subject_seeds("eval", 10, seed=1), SyntheticSpec(shelf_goals=0))
    training = TrainingConfig(rows_per_epoch=100_000, max_minutes=args.minutes, batch_size=512)
    report: dict = {"settings": vars(args)}
    for name, convert in (("watch barometer", lambda d: d), ("perfect barometer", with_perfect_barometer)):
        result = train_pose_model(PoseModelConfig.paper_ff("sixd"), convert(train), convert(val), training)
        report[name] = evaluate(PosePredictor(result.model), convert(test), mc_samples=30)["overall"]
        print(name, json.dumps(report[name]), flush=True)
    report["oracles"] = {}
    for name, parts in ORACLES.items():
        report["oracles"][name] = oracle_error(train, test, parts, args.minutes)
        print("oracle:", name, json.dumps(report["oracles"][name]), flush=True)
    RESULTS.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
