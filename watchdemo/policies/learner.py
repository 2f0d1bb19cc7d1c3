"""The small interface every learner implements, and the Stable-Baselines3 machinery most of them share.

A :class:`Learner` turns demos into a policy saved in a run folder; each algorithm is one module
(:mod:`~watchdemo.policies.gail`, :mod:`~watchdemo.policies.bc`, :mod:`~watchdemo.policies.ppo`,
:mod:`~watchdemo.policies.scripted`), as Stable-Baselines3 keeps one algorithm per module.
:class:`SB3Learner` is the common shape of those whose policy is an SB3 PPO network: make the envs,
make (or resume) the PPO model, wrap the env the policy acts in, optionally pretrain, learn with
checkpoints, save. Only what goes to disk is not SB3's: runs are saved and resumed as tensors and
JSON (:mod:`watchdemo.policies.serialization`), never pickle.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from imitation.algorithms import bc
from imitation.data import rollout
from imitation.util import logger as imitation_logger
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    SubprocVecEnv,
    VecEnv,
    VecNormalize,
)

from watchdemo.core.files import atomic_path, atomic_write_json
from watchdemo.policies import runs, serialization
from watchdemo.policies.config import TrainConfig
from watchdemo.policies.rewards import OutcomeTerms
from watchdemo.policies.selection import BestCheckpoint


class Learner:
    """One way to get a placing policy; subclasses are one algorithm each.

    Attributes:
        needs_demos: whether it learns from demos (``train`` refuses to start without them).
        relabels_demos: whether it gets the demos relabelled (``TrainConfig.relabel``) or as recorded.
        resumable: whether ``--resume`` continues it from a checkpoint.
    """

    needs_demos = False
    relabels_demos = True
    resumable = False

    def __init__(self, config: TrainConfig, out: Path) -> None:
        self.config, self.out = config, out

    def fit(self, demos: list, done: int) -> dict[str, Any]:
        """Learn from ``demos`` (trajectories; ``done`` steps already trained) and save the run's
        files into ``out``; return the figures for ``train.json`` (at least ``timesteps``)."""
        raise NotImplementedError


class SB3Learner(Learner):
    """A learner whose policy is an SB3 PPO network; subclasses choose the env, pretraining and learning.

    Attributes:
        rewarded: whether the policy learns from rewards (then the outcome terms, collision
            penalty and success bonus, are added to them).
        reward_net: a learnt reward to save with the run (GAIL's discriminator), or None.
    """

    rewarded = False
    reward_net: Any = None

    def fit(self, demos: list, done: int) -> dict[str, Any]:
        config, checkpoint = self.config, self.out / runs.CHECKPOINT
        th.set_num_threads(1)  # small MLPs: one thread is fastest, and the machine is shared
        self.rng = np.random.default_rng(config.seed)
        self.logger = imitation_logger.configure(str(self.out / runs.TENSORBOARD), ["tensorboard", "csv"])
        venv = make_venv(config)
        model = new_model(config, venv, self.out / runs.TENSORBOARD)
        if done:  # the checkpoint's weights and optimiser state into a model built from the run's config
            serialization.load_weights(model.policy, checkpoint / runs.POLICY)
            serialization.load_weights(model.policy.optimizer, checkpoint / runs.OPTIMIZER)
            model.num_timesteps = done
        # The policy acts in the learner's env (then optionally normalised); discriminators and task
        # terms always see raw observations, only the policy sees normalised ones.
        policy_env = self.policy_env(venv, model, demos, done)
        if self.rewarded and (config.collision_penalty or config.success_bonus):
            policy_env = OutcomeTerms(policy_env, config.collision_penalty, config.success_bonus)
        normalizer = None
        if config.normalize:
            normalizer = normalizer_for(policy_env, demos, checkpoint if done else None)
            policy_env = normalizer
        model.set_env(policy_env)
        if not done:
            self.pretrain(model, demos, normalizer)
        selector = BestCheckpoint(self.out) if config.select_best and self.resumable else None
        checkpointer = Checkpointer(self.out, config.checkpoint_every, done, selector)
        rounds = (config.timesteps - done) // config.round_steps
        if rounds:
            self.learn(model, rounds * config.round_steps, checkpointer, normalizer)
        if self.resumable:
            checkpointer.maybe_save(model, normalizer, self.reward_net, force=True)
        save_artifacts(self.out, model, normalizer, self.reward_net)
        venv.close()
        summary = {"timesteps": int(model.num_timesteps), "trained_steps": int(model.num_timesteps) - done}
        if selector is not None:
            summary["selected"] = selector.restore()
        return summary

    def policy_env(self, venv: VecEnv, model: PPO, demos: list, done: int) -> VecEnv:
        """The env the policy acts in (before normalisation): the plain training envs by default."""
        return venv

    def pretrain(self, model: PPO, demos: list, normalizer: VecNormalize | None) -> None:
        """Anything before learning, on a fresh run (not on resume): nothing by default."""

    def learn(self, model: PPO, steps: int, checkpointer: Checkpointer, normalizer: VecNormalize | None) -> None:
        """Learn for ``steps`` env steps, checkpointing between rounds: nothing by default."""


def make_venv(config: TrainConfig) -> VecEnv:
    """``n_envs`` flattened shelf envs drawing goals from the training set, Monitor-wrapped, seeded."""
    from watchdemo.envs import make_env

    return make_vec_env(
        make_env,
        n_envs=config.n_envs,
        seed=config.seed,
        vec_env_cls=SubprocVecEnv if config.vec_env == "subproc" else DummyVecEnv,
        env_kwargs={"goals": config.train_goals, "seed": config.train_goal_seed, "flatten": True,
                    "perturb_share": config.train_perturb},
    )


def new_model(config: TrainConfig, env: VecEnv, tensorboard: Path) -> PPO:
    """The PPO model: the GAIL generator, the PPO baseline, and the network BC trains."""
    return PPO(
        "MlpPolicy",
        env,
        n_steps=config.n_steps,
        batch_size=config.batch_size,
        n_epochs=config.n_epochs,
        learning_rate=config.learning_rate,
        gamma=config.gamma,
        ent_coef=config.ent_coef,
        seed=config.seed,
        device="cpu",
        tensorboard_log=str(tensorboard),
    )


def normalizer_for(env: VecEnv, demos: list, saved: Path | None) -> VecNormalize:
    """Observations-only ``VecNormalize``: with the statistics saved in folder ``saved``, or first ones from the demos."""
    if saved is not None:
        return serialization.load_normalizer(saved, env, training=True)
    normalizer = VecNormalize(env, norm_obs=True, norm_reward=False)
    if demos:
        normalizer.obs_rms.update(np.concatenate([t.obs for t in demos]))
    return normalizer


def behaviour_clone(model: PPO, demos: list, epochs: int, normalizer: VecNormalize | None, rng, logger) -> None:
    """Train ``model.policy`` to reproduce the demos' actions (``imitation``'s ``bc.BC``), in place."""
    transitions = rollout.flatten_trajectories(demos)
    if normalizer is not None:
        transitions = dataclasses.replace(
            transitions,
            obs=normalizer.normalize_obs(transitions.obs),
            next_obs=normalizer.normalize_obs(transitions.next_obs),
        )
    trainer = bc.BC(
        observation_space=model.observation_space,
        action_space=model.action_space,
        rng=rng,
        policy=model.policy,
        demonstrations=transitions,
        batch_size=min(64, len(transitions)),
        optimizer_kwargs={"lr": model.learning_rate},
        custom_logger=logger,
    )
    trainer.train(n_epochs=epochs, progress_bar=True, log_interval=10_000)


class Checkpointer:
    """Save the model, its normaliser and the discriminator to ``run/checkpoint`` every so many steps
    (and, with a ``selector``, score each checkpoint and keep the best: :mod:`~watchdemo.policies.selection`).

    Only between rounds (after a PPO update, before the next rollout), so that a checkpoint's step
    count is a whole number of rounds and its weights have learnt from every one of those steps:
    ``--resume`` then trains exactly the rounds left and ends where an uninterrupted run would. The
    folder is replaced whole (:func:`watchdemo.core.files.atomic_path`): a kill while saving leaves
    the previous checkpoint, never a mix of two.
    """

    def __init__(self, run: Path, every: int, done: int = 0, selector: BestCheckpoint | None = None) -> None:
        self.folder = run / runs.CHECKPOINT
        self.every = every
        self.selector = selector
        self._last = done

    def maybe_save(self, model: PPO, normalizer: VecNormalize | None, reward_net: Any = None, force: bool = False) -> None:
        if not force and model.num_timesteps - self._last < self.every:
            return
        self._last = model.num_timesteps
        with atomic_path(self.folder) as folder:
            folder.mkdir()
            save_artifacts(folder, model, normalizer, reward_net)
            atomic_write_json(folder / runs.PROGRESS, {"timesteps": int(model.num_timesteps)})
        # A run's only checkpoint, its last, leaves nothing to choose: it is not scored.
        if self.selector is not None and (self.selector.history or not force) and self.selector.scored_last != model.num_timesteps:
            self.selector.consider(self.folder, model.num_timesteps, model.policy, normalizer)


class CheckpointCallback(BaseCallback):
    """SB3 callback that hands PPO's progress to a :class:`Checkpointer` as each rollout starts (between updates)."""

    def __init__(self, checkpointer: Checkpointer, normalizer: VecNormalize | None) -> None:
        super().__init__()
        self.checkpointer, self.normalizer = checkpointer, normalizer

    def _on_rollout_start(self) -> None:
        self.checkpointer.maybe_save(self.model, self.normalizer)

    def _on_step(self) -> bool:
        return True


def save_artifacts(folder: Path, model: PPO, normalizer: VecNormalize | None, reward_net: Any = None) -> None:
    """Write the policy (and its optimiser), the normaliser statistics and the discriminator weights into ``folder``."""
    if normalizer is not None:
        serialization.save_normalizer(folder, normalizer)
    serialization.save_policy(folder, model.policy)
    if reward_net is not None:
        serialization.save_weights(reward_net, folder / runs.DISCRIMINATOR)
