"""Training a pose network: MAE on standardised targets, Adam, early stopping on held-out subjects.

Defaults are the seed paper's (Adam, learning rate 1e-3, mean absolute error, at most 200 epochs,
stop after 10 epochs without improvement of the validation loss); the best epoch's weights are kept.
An epoch may be a random subset of the training windows (``rows_per_epoch``) so that early stopping
looks often on large data sets, and a wall-clock budget (``max_minutes``) bounds training on a busy
CPU. Validation subjects must not be training subjects: the caller splits by subject.
"""

from __future__ import annotations

import copy
import dataclasses
import time

import numpy as np
import torch
from tqdm.auto import tqdm

from watchdemo.pose.dataset import PoseDataset
from watchdemo.pose.features import feature_statistics, window_indices
from watchdemo.pose.models import PoseModel, PoseModelConfig
from watchdemo.pose.targets import encode_targets


@dataclasses.dataclass(frozen=True)
class TrainingConfig:
    """Optimisation settings (paper defaults, plus budget knobs)."""

    learning_rate: float = 1e-3
    batch_size: int = 256
    max_epochs: int = 200
    patience: int = 10
    rows_per_epoch: int | None = None
    max_minutes: float | None = None
    seed: int = 0


@dataclasses.dataclass
class TrainingResult:
    """The trained model (best validation epoch) and the per-epoch history."""

    model: PoseModel
    history: list[dict[str, float]]
    best_epoch: int
    seconds: float


class WindowSampler:
    """Windows of a :class:`PoseDataset` as model inputs and standardised targets (torch tensors)."""

    def __init__(self, data: PoseDataset, config: PoseModelConfig, targets: np.ndarray):
        columns = config.n_features
        self.features = torch.from_numpy(np.ascontiguousarray(data.features[:, :columns]))
        self.targets = torch.from_numpy(targets)
        self.sequence_start = data.sequence_start
        self.window = config.window

    def __len__(self) -> int:
        return len(self.targets)

    def batch(self, rows: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        index = torch.from_numpy(window_indices(rows, self.sequence_start, self.window))
        return self.features[index], self.targets[torch.from_numpy(rows)]


def build_model(config: PoseModelConfig, train: PoseDataset) -> PoseModel:
    """An untrained model whose standardisation statistics come from ``train``."""
    feature_mean, feature_std = feature_statistics(train.features[:, : config.n_features])
    target_mean, target_std = feature_statistics(_targets(config, train))
    return PoseModel(config, feature_mean, feature_std, target_mean, target_std)


def train_pose_model(
    model_config: PoseModelConfig,
    train: PoseDataset,
    val: PoseDataset,
    config: TrainingConfig = TrainingConfig(),
    progress: bool = True,
) -> TrainingResult:
    """Train a new model on ``train``, early-stopping on ``val`` (see the module docstring)."""
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    model = build_model(model_config, train)
    standardize = lambda t: ((t - model.target_mean.numpy()) / model.target_std.numpy()).astype(np.float32)  # noqa: E731
    train_windows = WindowSampler(train, model_config, standardize(_targets(model_config, train)))
    val_windows = WindowSampler(val, model_config, standardize(_targets(model_config, val)))
    optimizer = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    rows_per_epoch = min(config.rows_per_epoch or len(train_windows), len(train_windows))

    best_loss, best_epoch, best_state = float("inf"), -1, None
    history: list[dict[str, float]] = []
    start = time.monotonic()
    epochs = tqdm(range(config.max_epochs), desc=f"train {model_config.arch}/{model_config.target}", disable=not progress)
    for epoch in epochs:
        model.train()
        rows = rng.permutation(len(train_windows))[:rows_per_epoch]
        total = 0.0
        for first in range(0, len(rows), config.batch_size):
            inputs, targets = train_windows.batch(rows[first : first + config.batch_size])
            loss = torch.nn.functional.l1_loss(model(inputs), targets)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(targets)
        val_loss = validation_loss(model, val_windows, config.batch_size * 8)
        history.append({"epoch": epoch, "train_loss": total / len(rows), "val_loss": val_loss})
        if val_loss < best_loss:
            best_loss, best_epoch, best_state = val_loss, epoch, copy.deepcopy(model.state_dict())
        epochs.set_postfix(train=f"{total / len(rows):.4f}", val=f"{val_loss:.4f}", best=best_epoch)
        out_of_time = config.max_minutes is not None and time.monotonic() - start > 60 * config.max_minutes
        if epoch - best_epoch >= config.patience or out_of_time:
            break
    model.load_state_dict(best_state)
    model.eval()
    return TrainingResult(model=model, history=history, best_epoch=best_epoch, seconds=time.monotonic() - start)


@torch.no_grad()
def validation_loss(model: PoseModel, windows: WindowSampler, batch_size: int) -> float:
    """Mean absolute error of the deterministic model on every window, standardised units."""
    model.eval()
    total = 0.0
    for first in range(0, len(windows), batch_size):
        inputs, targets = windows.batch(np.arange(first, min(first + batch_size, len(windows))))
        total += torch.nn.functional.l1_loss(model(inputs), targets, reduction="sum").item()
    return total / (len(windows) * windows.targets.shape[1])


def _targets(config: PoseModelConfig, data: PoseDataset) -> np.ndarray:
    return encode_targets(
        config.target, data.upper.astype(np.float64), data.lower.astype(np.float64), data.upper_len, data.lower_len
    )
