"""Policies, their optimiser, observation statistics and discriminators as tensors and JSON, never pickle.

Unpickling runs whatever a crafted file asks it to, and policies are what people share; so nothing
here unpickles. Weights are plain state dicts written with ``torch.save`` and read back with
``torch.load(weights_only=True)``, which accepts tensors and plain containers only. What it takes
to rebuild the objects is JSON: the SB3 policy's class and constructor arguments (classes by name,
from a fixed table), its spaces' bounds, and the normaliser's statistics. Anything unreadable,
crafted or out of place is a :class:`UserError` naming the file. The file names are
:mod:`watchdemo.policies.runs`'; ``watchdemo convert`` (:mod:`watchdemo.policies.convert`) rewrites
the pickle files of older runs in this form.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium.spaces import Box
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from watchdemo.core.errors import UserError, one_line
from watchdemo.core.files import atomic_path, atomic_write_json
from watchdemo.policies import runs

#: The policy classes a policy.json may name (PPO's ``MlpPolicy`` is ``ActorCriticPolicy``).
POLICY_CLASSES = {cls.__name__: cls for cls in (ActorCriticPolicy,)}
#: The classes a policy's constructor arguments may name, for the arguments that take a class.
ARGUMENT_CLASSES = {cls.__name__: cls for cls in (th.nn.Tanh, th.nn.ReLU, FlattenExtractor, th.optim.Adam)}
CLASS_ARGUMENTS = ("activation_fn", "features_extractor_class", "optimizer_class")


def save_policy(folder: Path, policy: ActorCriticPolicy) -> None:
    """Write ``policy``'s weights, its optimiser's state and how to rebuild it into ``folder``.

    Raises:
        ValueError: the policy uses a class this module cannot name (add it to the tables above).
    """
    if POLICY_CLASSES.get(type(policy).__name__) is not type(policy):
        raise ValueError(f"cannot save a {type(policy).__name__}: add it to POLICY_CLASSES")
    arguments = policy._get_constructor_parameters()  # what SB3 itself saves to rebuild a policy
    spec = {
        "class": type(policy).__name__,
        "observation_space": _box_spec(arguments.pop("observation_space")),
        "action_space": _box_spec(arguments.pop("action_space")),
        "arguments": {
            k: _class_name(v) if k in CLASS_ARGUMENTS else v for k, v in arguments.items() if k != "lr_schedule"
        },
    }
    atomic_write_json(folder / runs.POLICY_SPEC, spec)
    save_weights(policy.optimizer, folder / runs.OPTIMIZER)
    save_weights(policy, folder / runs.POLICY)  # last: its presence marks a complete save


def save_weights(source: Any, path: Path) -> None:
    """Write the state dict of ``source`` (a module or an optimiser) to ``path``, atomically."""
    with atomic_path(path) as partial:
        th.save(source.state_dict(), partial)


def load_policy(folder: Path) -> ActorCriticPolicy:
    """The policy saved in ``folder``, rebuilt from ``policy.json`` and ``policy.pt``, ready to act.

    Its optimiser is a stand-in with learning rate 0 (acting needs none; ``--resume`` rebuilds the
    whole PPO model and loads the saved optimiser state with :func:`load_weights`).
    """
    path = folder / runs.POLICY_SPEC
    spec = runs.read_json(path)
    try:
        arguments = {k: _named_class(v) if k in CLASS_ARGUMENTS else v for k, v in spec["arguments"].items()}
        policy = POLICY_CLASSES[spec["class"]](
            _box(spec["observation_space"]), _box(spec["action_space"]), lambda _: 0.0, **arguments
        )
    except (KeyError, TypeError, ValueError, AttributeError) as error:
        raise UserError(f"{path} does not describe a policy watchdemo rebuilds ({error!r}): retrain the run") from None
    load_weights(policy, folder / runs.POLICY)
    policy.set_training_mode(False)
    return policy


def load_weights(target: Any, path: Path) -> None:
    """Load the plain state dict in ``path`` into ``target`` (a module or an optimiser).

    Raises:
        UserError: the file is missing, not a plain state dict (a pickle that would run code is one
            such file: it is refused before any of it runs), or does not fit ``target``.
    """
    try:
        with warnings.catch_warnings():  # a crafted file's pickle protocol draws a warning before it is refused
            warnings.filterwarnings("ignore", "Detected pickle protocol", UserWarning)
            state = th.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise UserError(f"{path} is missing: retrain the run") from None
    except Exception as error:  # a crafted or broken file can fail in any of torch's many ways
        raise UserError(f"refused {path}: not a plain tensor file ({type(error).__name__}); retrain the run") from None
    try:
        target.load_state_dict(state)
    except (RuntimeError, KeyError, TypeError, ValueError, IndexError, AttributeError) as error:
        raise UserError(
            f"{path} does not fit this {type(target).__name__} ({one_line(error)}); retrain the run"
        ) from None


def save_normalizer(folder: Path, normalizer: VecNormalize) -> None:
    """Write the observation statistics of ``normalizer`` (which normalises observations only) into ``folder``."""
    stats = normalizer.obs_rms
    atomic_write_json(folder / runs.NORMALIZER, {
        "mean": stats.mean.tolist(), "var": stats.var.tolist(), "count": float(stats.count),
        "clip_obs": float(normalizer.clip_obs), "epsilon": float(normalizer.epsilon),
    })


def load_normalizer(folder: Path, venv: VecEnv, training: bool) -> VecNormalize:
    """``venv`` normalised with the statistics saved in ``folder``; they go on updating if ``training``.

    Raises:
        UserError: the statistics are unreadable or do not fit ``venv``'s observations.
    """
    path = folder / runs.NORMALIZER
    saved = runs.read_json(path)
    shape = venv.observation_space.shape
    try:
        mean, var = (np.asarray(saved[key], dtype=np.float64) for key in ("mean", "var"))
        count, clip_obs, epsilon = (float(saved[key]) for key in ("count", "clip_obs", "epsilon"))
    except (KeyError, TypeError, ValueError) as error:
        raise UserError(f"{path} is not a watchdemo normaliser ({error!r}): retrain the run") from None
    if mean.shape != shape or var.shape != shape:
        raise UserError(f"{path} holds statistics of shape {mean.shape}, the observations are {shape}: retrain the run")
    normalizer = VecNormalize(
        venv, training=training, norm_obs=True, norm_reward=False, clip_obs=clip_obs, epsilon=epsilon
    )
    normalizer.obs_rms.mean, normalizer.obs_rms.var, normalizer.obs_rms.count = mean, var, count
    return normalizer


def _box_spec(space: Box) -> dict[str, Any]:
    if type(space) is not Box:
        raise ValueError(f"cannot save a policy on a {type(space).__name__} space, only on a Box")
    return {"low": space.low.tolist(), "high": space.high.tolist(), "dtype": str(space.dtype)}


def _box(spec: dict[str, Any]) -> Box:
    dtype = np.dtype(spec["dtype"])
    return Box(np.asarray(spec["low"], dtype=dtype), np.asarray(spec["high"], dtype=dtype), dtype=dtype)


def _class_name(cls: type) -> str:
    if ARGUMENT_CLASSES.get(cls.__name__) is not cls:
        raise ValueError(f"cannot save a policy built with {cls}: add it to ARGUMENT_CLASSES")
    return cls.__name__


def _named_class(name: str) -> type:
    if name not in ARGUMENT_CLASSES:
        raise ValueError(f"unknown class {name!r}")
    return ARGUMENT_CLASSES[name]
