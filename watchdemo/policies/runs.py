"""The run folder: what ``watchdemo train`` writes and ``watchdemo eval`` reads.

Nothing in a run folder is pickle, so loading a run (even one from someone else) never runs code:
weights are plain state dicts read with ``torch.load(weights_only=True)`` and everything else is
JSON (the format is :mod:`watchdemo.policies.serialization`'s). A run folder ``RUN`` holds:

* ``config.json``: the full :class:`TrainConfig`, plus the demos' source, count and SHA-256;
* ``policy.pt`` and ``policy.json``: the SB3 policy's weights (a state dict), and its class,
  constructor arguments (net_arch, activation, ...) and spaces, to rebuild it (BC policies are PPO
  policies too, so every learned run loads the same way; none for ``scripted``);
* ``optimizer.pt``: the state dict of the policy's Adam optimiser, for ``--resume``;
* ``normalizer.json``: the observation statistics (mean, var, count, clip_obs, epsilon), when
  ``normalize`` is on;
* ``discriminator.pt``: the GAIL discriminator's state dict;
* ``checkpoint/``: the latest checkpoint (the same files and ``progress.json``), for ``--resume``;
  it is taken between rounds and replaced whole, so a kill leaves the previous one intact;
* ``tb/``: TensorBoard logs; ``train.json``: how the training went (steps, seconds).
* ``promp.json``, for ``promp`` runs instead of the policy files above: the ProMP's weight
  distribution (:mod:`watchdemo.policies.promp`).

Every file is written atomically (:mod:`watchdemo.core.files`): a kill leaves the old file or the
new one, never half of one.

Runs from older watchdemo versions hold ``policy.zip`` (SB3's format, which pickles) and
``vecnormalize.pkl`` instead; they are refused, with a pointer to ``watchdemo convert RUN``
(:mod:`watchdemo.policies.convert`), the one command that reads them, meant for one's own runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import numpy as np

from watchdemo.core.errors import UserError
from watchdemo.core.files import read_json, recover
from watchdemo.policies.config import TrainConfig

CONFIG = "config.json"
POLICY = "policy.pt"
POLICY_SPEC = "policy.json"
OPTIMIZER = "optimizer.pt"
NORMALIZER = "normalizer.json"
DISCRIMINATOR = "discriminator.pt"
CHECKPOINT = "checkpoint"
PROGRESS = "progress.json"
SUMMARY = "train.json"
TENSORBOARD = "tb"
#: The pickle files of older runs: read by ``watchdemo convert`` alone.
PICKLED_POLICY = "policy.zip"
PICKLED_NORMALIZER = "vecnormalize.pkl"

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
    saved = read_json(path)
    if not isinstance(saved.get("config"), dict) or not isinstance(saved.get("demos"), dict):
        raise UserError(f"{path} is not a run's config (no 'config' and 'demos' objects): retrain the run")
    return saved


def checkpoint_steps(run: Path) -> int:
    """The env steps that ``run``'s checkpoint has trained (0 where there is none yet).

    A checkpoint save that a kill cut short is finished first (:func:`watchdemo.core.files.recover`).

    Raises:
        UserError: ``progress.json`` is unreadable or holds no step count.
    """
    folder = Path(run) / CHECKPOINT
    recover(folder)
    path = folder / PROGRESS
    if not path.is_file():
        return 0
    steps = read_json(path).get("timesteps")
    if type(steps) is not int or steps < 0:
        raise UserError(f"{path} holds no step count: remove {folder} to train {run} again from the start")
    return steps


def run_config(run: Path) -> TrainConfig:
    """The :class:`TrainConfig` a run was trained with."""
    return TrainConfig.from_dict(read_run(run)["config"])


def refuse_pickled(run: Path, folder: Path) -> None:
    """Refuse ``folder`` (``run`` or its checkpoint) if it holds an older run's pickle files and not ours.

    Raises:
        UserError: ``folder`` has ``policy.zip`` or ``vecnormalize.pkl`` but no ``policy.pt``.
    """
    pickled = [name for name in (PICKLED_POLICY, PICKLED_NORMALIZER) if (folder / name).is_file()]
    if pickled and not (folder / POLICY).is_file():
        raise UserError(
            f"{run} was saved by an older watchdemo as pickle ({', '.join(pickled)}), which is never loaded because "
            f"unpickling can run code: convert it with 'watchdemo convert {run}' (which runs nothing the files hold), "
            f"or retrain it with 'watchdemo train'"
        )


class SB3Controller:
    """An SB3 policy as a controller: flatten the Dict observation, normalise it, act deterministically."""

    def __init__(self, policy: Any, dict_space: Any, normalizer: Any = None) -> None:
        self.policy = policy
        self.dict_space = dict_space
        self.normalizer = normalizer

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        from gymnasium.spaces import flatten

        flat = flatten(self.dict_space, obs)[None]
        if self.normalizer is not None:
            flat = self.normalizer.normalize_obs(flat)
        action, _ = self.policy.predict(flat, deterministic=True)
        return action[0]


def load_controller(run: Path, env: Any) -> Controller:
    """The policy of ``run`` as a controller for the Dict-observation ``env``, rebuilt from tensors and JSON.

    Raises:
        UserError: the run is unfinished, holds an older run's pickle files, or its files are
            missing, unreadable or not what ``watchdemo train`` writes.
    """
    run = Path(run)
    config = run_config(run)
    if config.algo == "scripted":
        from watchdemo.envs.controllers import via_point_controller

        return via_point_controller(env)
    if config.algo == "promp":
        from watchdemo.policies import promp

        return promp.load_controller(run, env)
    refuse_pickled(run, run)
    if not (run / POLICY).is_file():
        raise UserError(f"{run} has no {POLICY} yet: finish it with 'watchdemo train --resume --out {run}'")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from watchdemo.envs import make_env
    from watchdemo.policies import serialization

    policy = serialization.load_policy(run)
    normalizer = None
    if config.normalize:
        normalizer = serialization.load_normalizer(run, DummyVecEnv([lambda: make_env(flatten=True)]), training=False)
    return SB3Controller(policy, env.unwrapped.observation_space, normalizer)
