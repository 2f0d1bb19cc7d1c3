"""Train a shelf-placement policy: GAIL (the paper's learner), BC, PPO on the task term, a ProMP, or the scripted expert.

Read :func:`train` top to bottom: make the run folder, relabel the demos, make the envs, make (or
resume) the PPO model, optionally warm-start it by behaviour cloning, then run the chosen learner,
checkpointing as it goes. Everything is ``imitation`` and Stable-Baselines3 machinery: GAIL with a
``BasicRewardNet`` discriminator and a PPO generator, ``bc.BC``, ``RewardVecEnvWrapper``,
``VecNormalize``, SB3 callbacks. Only what goes to disk is not SB3's: runs are saved and resumed as
tensors and JSON (:mod:`watchdemo.policies.serialization`), never pickle. The run folder's layout is
in :mod:`watchdemo.policies.runs`. The ProMP learner is no network: it has its own module,
:mod:`watchdemo.policies.promp`, and :func:`train` hands it the demos.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from imitation.algorithms import bc
from imitation.data import rollout
from imitation.rewards.reward_nets import BasicRewardNet
from imitation.rewards.reward_wrapper import RewardVecEnvWrapper
from imitation.util import logger as imitation_logger
from imitation.util.networks import RunningNorm
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    SubprocVecEnv,
    VecEnv,
    VecNormalize,
)

from watchdemo.core.errors import UserError
from watchdemo.policies import runs, serialization
from watchdemo.policies.augment import relabel
from watchdemo.policies.config import TrainConfig, save_json
from watchdemo.policies.demos import Demonstrations
from watchdemo.policies.rewards import OutcomeTerms, TaskTermGAIL, task_reward_fn


#: The learners that learn from demos.
DEMO_LEARNERS = ("gail", "bc", "promp")


def make_venv(config: TrainConfig) -> VecEnv:
    """``n_envs`` flattened shelf envs drawing goals from the training set, Monitor-wrapped, seeded."""
    from watchdemo.envs import make_env

    return make_vec_env(
        make_env,
        n_envs=config.n_envs,
        seed=config.seed,
        vec_env_cls=SubprocVecEnv if config.vec_env == "subproc" else DummyVecEnv,
        env_kwargs={"goals": config.train_goals, "seed": config.train_goal_seed, "flatten": True},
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
    """Save the model, its normaliser and the discriminator to ``run/checkpoint`` every so many steps."""

    def __init__(self, run: Path, every: int, done: int = 0) -> None:
        self.folder = run / runs.CHECKPOINT
        self.every = every
        self._last = done

    def maybe_save(self, model: PPO, normalizer: VecNormalize | None, reward_net: Any = None, force: bool = False) -> None:
        if not force and model.num_timesteps - self._last < self.every:
            return
        self._last = model.num_timesteps
        self.folder.mkdir(exist_ok=True)
        save_artifacts(self.folder, model, normalizer, reward_net)
        save_json(self.folder / runs.PROGRESS, {"timesteps": int(model.num_timesteps)})


class CheckpointCallback(BaseCallback):
    """SB3 callback that hands PPO's progress to a :class:`Checkpointer`."""

    def __init__(self, checkpointer: Checkpointer, normalizer: VecNormalize | None) -> None:
        super().__init__()
        self.checkpointer, self.normalizer = checkpointer, normalizer

    def _on_step(self) -> bool:
        self.checkpointer.maybe_save(self.model, self.normalizer)
        return True


def save_artifacts(folder: Path, model: PPO, normalizer: VecNormalize | None, reward_net: Any = None) -> None:
    """Write the policy (and its optimiser), the normaliser statistics and the discriminator weights into ``folder``."""
    if normalizer is not None:
        serialization.save_normalizer(folder, normalizer)
    serialization.save_policy(folder, model.policy)
    if reward_net is not None:
        th.save(reward_net.state_dict(), folder / runs.DISCRIMINATOR)


def prepare_run(
    out: Path, config: TrainConfig, demos: Demonstrations | None, resume: bool, timesteps: int | None = None
) -> tuple[TrainConfig, int]:
    """Create ``out`` (or reopen it for ``resume``); return the config to use and the steps already done.

    On ``resume`` the run's own config is used; ``timesteps``, if given, replaces its budget (to
    train a finished run for longer).

    Raises:
        UserError: ``out`` is already a run and ``resume`` is off; or there is nothing to resume;
            or the demos differ from the ones the run started with.
    """
    digest = None if demos is None else demos.digest
    if resume:
        saved = runs.read_run(out)
        config = TrainConfig.from_dict({**saved["config"], **({"timesteps": timesteps} if timesteps else {})})
        if saved["demos"]["sha256"] != digest:
            raise UserError(f"{out} was trained on other demos ({saved['demos']['source']}); resume with those")
        if config.algo not in ("gail", "ppo"):
            raise UserError(f"--resume applies to gail and ppo runs; {config.algo} runs train in one go")
        progress = out / runs.CHECKPOINT / runs.PROGRESS
        done = runs.read_json(progress)["timesteps"] if progress.is_file() else 0
        if done:
            runs.refuse_pickled(out, out / runs.CHECKPOINT)
        save_json(out / runs.CONFIG, {**saved, "config": config.to_dict()})
        return config, done
    if (out / runs.CONFIG).exists():
        raise UserError(f"{out} is already a training run: pass --resume to continue it, or choose another --out")
    if config.algo in DEMO_LEARNERS and demos is None:
        raise UserError(f"--algo {config.algo} learns from demos: give --demos DEMOS")
    out.mkdir(parents=True, exist_ok=True)
    source = {"source": None if demos is None else demos.source, "count": 0 if demos is None else len(demos.trajectories)}
    save_json(out / runs.CONFIG, {"config": config.to_dict(), "demos": {**source, "sha256": digest}})
    return config, 0


def train(
    config: TrainConfig,
    demos: Demonstrations | None,
    out: Path,
    resume: bool = False,
    timesteps: int | None = None,
) -> dict[str, Any]:
    """Train (or resume) a run into folder ``out``; return the summary also written to ``out/train.json``.

    ``demos`` are needed by ``gail``, ``bc`` and ``promp`` (``ppo`` and ``scripted`` ignore them; a resumed
    run must get the same demos it started with). On ``resume``, ``config`` is ignored for the
    run's own, and ``timesteps`` (if given) sets a new budget.
    """
    out = Path(out)
    config, done = prepare_run(out, config, demos, resume, timesteps)
    started = time.perf_counter()
    summary: dict[str, Any] = {"algo": config.algo, "seed": config.seed}
    if config.algo == "scripted":  # the via-point expert: nothing to learn, eval runs it from the config
        summary.update(timesteps=0, seconds=0.0)
        save_json(out / runs.SUMMARY, summary)
        return summary
    if config.algo == "promp":
        from watchdemo.policies.promp import train_promp

        summary.update(train_promp(config, demos.trajectories, out), timesteps=0)
        summary["seconds"] = round(time.perf_counter() - started, 1)
        save_json(out / runs.SUMMARY, summary)
        return summary
    th.set_num_threads(1)  # small MLPs: one thread is fastest, and the machine is shared
    rng = np.random.default_rng(config.seed)
    trajectories = relabel(demos.trajectories, config.relabel, config.demo_lift) if demos is not None else []
    summary["demos_used"] = len(trajectories)
    logger = imitation_logger.configure(str(out / runs.TENSORBOARD), ["tensorboard", "csv"])

    venv = make_venv(config)
    checkpoint = out / runs.CHECKPOINT
    model = new_model(config, venv, out / runs.TENSORBOARD)
    if done:  # the checkpoint's weights and optimiser state into a model built from the run's config
        serialization.load_weights(model.policy, checkpoint / runs.POLICY)
        serialization.load_weights(model.policy.optimizer, checkpoint / runs.OPTIMIZER)
        model.num_timesteps = done

    # The env the policy acts in: GAIL's (discriminator reward, plus the task term), PPO's (the
    # task term alone) or the plain one (BC), then optionally normalised. The discriminator and the
    # task term always see raw observations; only the policy sees normalised ones.
    reward_net = gail = None
    if config.algo == "gail":
        reward_net = BasicRewardNet(
            venv.observation_space,
            venv.action_space,
            normalize_input_layer=RunningNorm if config.normalize else None,
        )
        if done:
            serialization.load_weights(reward_net, checkpoint / runs.DISCRIMINATOR)
        gail = TaskTermGAIL(
            demonstrations=trajectories,
            demo_batch_size=min(config.demo_batch_size, sum(len(t) for t in trajectories)),
            venv=venv,
            gen_algo=model,
            reward_net=reward_net,
            task_weight=config.task_weight,
            task_axes=config.task_axes,
            task_clearance=config.task_clearance,
            n_disc_updates_per_round=config.disc_updates,
            disc_opt_kwargs={"lr": config.disc_learning_rate},
            custom_logger=logger,
            log_dir=str(out / runs.TENSORBOARD),
        )
        policy_env: VecEnv = gail.venv_train
    elif config.algo == "ppo":
        policy_env = RewardVecEnvWrapper(venv, reward_fn=task_reward_fn(config.task_weight, config.task_axes, config.task_clearance))
    else:
        policy_env = venv
    if config.algo in ("gail", "ppo") and (config.collision_penalty or config.success_bonus):
        policy_env = OutcomeTerms(policy_env, config.collision_penalty, config.success_bonus)
    normalizer = None
    if config.normalize:
        normalizer = normalizer_for(policy_env, trajectories, checkpoint if done else None)
        policy_env = normalizer
    model.set_env(policy_env)

    if not done and (config.algo == "bc" or (config.algo == "gail" and config.warm_start_epochs)):
        epochs = config.bc_epochs if config.algo == "bc" else config.warm_start_epochs
        behaviour_clone(model, trajectories, epochs, normalizer, rng, logger)

    checkpointer = Checkpointer(out, config.checkpoint_every, done)
    rounds = (config.timesteps - done) // config.round_steps
    if gail is not None and rounds:
        gail.train(rounds * config.round_steps, callback=lambda _: checkpointer.maybe_save(model, normalizer, reward_net))
    elif config.algo == "ppo" and rounds:
        model.learn(
            rounds * config.round_steps,
            callback=CheckpointCallback(checkpointer, normalizer),
            reset_num_timesteps=False,
            progress_bar=True,
            tb_log_name="ppo",
        )
    if config.algo in ("gail", "ppo"):
        checkpointer.maybe_save(model, normalizer, reward_net, force=True)
    save_artifacts(out, model, normalizer, reward_net)
    venv.close()
    seconds = time.perf_counter() - started
    trained = int(model.num_timesteps) - done if config.algo != "bc" else 0
    summary.update(
        timesteps=int(model.num_timesteps) if config.algo != "bc" else 0,
        seconds=round(seconds, 1),
        steps_per_second=round(trained / seconds, 1) if trained else None,
    )
    save_json(out / runs.SUMMARY, summary)
    return summary
