"""The run folder: what ``watchdemo train`` writes and ``watchdemo eval`` reads.

A run folder ``RUN`` holds:

* ``config.json``: the full :class:`TrainConfig`, plus the demos' source, count and SHA-256;
* ``policy.zip``: the policy, loadable with plain ``stable_baselines3.PPO.load`` (BC policies are
  saved as a PPO model too, so every learned run loads the same way; none for ``scripted``);
* ``vecnormalize.pkl``: the observation statistics, when ``normalize`` is on (SB3 ``VecNormalize``);
* ``discriminator.pt``: the GAIL discriminator's weights;
* ``checkpoint/``: the latest checkpoint (the same files and ``progress.json``), for ``--resume``;
* ``tb/``: TensorBoard logs; ``train.json``: how the training went (steps, seconds).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

import numpy as np

from watchdemo.errors import UserError
from watchdemo.policies.config import TrainConfig

CONFIG = "config.json"
POLICY = "policy.zip"
NORMALIZER = "vecnormalize.pkl"
DISCRIMINATOR = "discriminator.pt"
CHECKPOINT = "checkpoint"
PROGRESS = "progress.json"
SUMMARY = "train.json"
TENSORBOARD = "tb"

#: A controller maps the env's Dict observation to an action (as ``watchdemo.envs.controllers``).
Controller = Callable[[dict[str, np.ndarray]], np.ndarray]


def read_run(run: Path) -> dict[str, Any]:
    """The contents of ``run/config.json``: ``config`` (a dict) and ``demos`` (source, count, sha256).

    Raises:
        UserError: ``run`` is not a run folder.
    """
    path = Path(run) / CONFIG
    if not path.is_file():
        raise UserError(f"{run} is not a training run (no {CONFIG}): make one with 'watchdemo train --out {run}'")
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise UserError(f"cannot read {path}: {error}") from None


def run_config(run: Path) -> TrainConfig:
    """The :class:`TrainConfig` a run was trained with."""
    return TrainConfig.from_dict(read_run(run)["config"])


class SB3Controller:
    """A saved SB3 policy as a controller: flatten the Dict observation, normalise it, act deterministically."""

    def __init__(self, model: Any, dict_space: Any, normalizer: Any = None) -> None:
        self.model = model
        self.dict_space = dict_space
        self.normalizer = normalizer

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        from gymnasium.spaces import flatten

        flat = flatten(self.dict_space, obs)[None]
        if self.normalizer is not None:
            flat = self.normalizer.normalize_obs(flat)
        action, _ = self.model.predict(flat, deterministic=True)
        return action[0]


def load_normalizer(path: Path) -> Any:
    """Saved ``VecNormalize`` statistics, frozen for evaluation."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from watchdemo.envs import make_env

    normalizer = VecNormalize.load(str(path), DummyVecEnv([lambda: make_env(flatten=True)]))
    normalizer.training = False
    return normalizer


def load_controller(run: Path, env: Any) -> Controller:
    """The policy of ``run`` as a controller for the Dict-observation ``env``.

    Raises:
        UserError: the run is unfinished or its files are missing.
    """
    config = run_config(run)
    if config.algo == "scripted":
        from watchdemo.envs.controllers import via_point_controller

        return via_point_controller(env)
    policy = Path(run) / POLICY
    if not policy.is_file():
        raise UserError(f"{run} has no {POLICY} yet: finish it with 'watchdemo train --resume --out {run}'")
    from stable_baselines3 import PPO

    model = PPO.load(str(policy), device="cpu")
    normalizer = load_normalizer(Path(run) / NORMALIZER) if config.normalize else None
    return SB3Controller(model, env.unwrapped.observation_space, normalizer)
