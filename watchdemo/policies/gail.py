"""GAIL, the seed paper's learner: ``imitation``'s adversarial imitation with a PPO generator.

The generator's reward is the discriminator's plus a dense task term (:class:`TaskTermGAIL`): the
demos carry the shape of the motion (over the board's edge), the task term the precision.
Optionally warm-started by behaviour cloning; resumable from checkpoints taken between rounds.
"""

from __future__ import annotations

from imitation.rewards.reward_nets import BasicRewardNet
from imitation.util.networks import RunningNorm
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from watchdemo.policies import runs, serialization
from watchdemo.policies.learner import Checkpointer, SB3Learner, behaviour_clone
from watchdemo.policies.rewards import TaskTermGAIL


class GAIL(SB3Learner):
    needs_demos = True
    resumable = True
    rewarded = True

    def policy_env(self, venv: VecEnv, model: PPO, demos: list, done: int) -> VecEnv:
        config = self.config
        self.reward_net = BasicRewardNet(
            venv.observation_space, venv.action_space, normalize_input_layer=RunningNorm if config.normalize else None
        )
        if done:
            serialization.load_weights(self.reward_net, self.out / runs.CHECKPOINT / runs.DISCRIMINATOR)
        self.trainer = TaskTermGAIL(
            demonstrations=demos,
            demo_batch_size=min(config.demo_batch_size, sum(len(t) for t in demos)),
            venv=venv,
            gen_algo=model,
            reward_net=self.reward_net,
            task_weight=config.task_weight,
            task_axes=config.task_axes,
            task_clearance=config.task_clearance,
            n_disc_updates_per_round=config.disc_updates,
            disc_opt_kwargs={"lr": config.disc_learning_rate},
            custom_logger=self.logger,
            log_dir=str(self.out / runs.TENSORBOARD),
        )
        return self.trainer.venv_train

    def pretrain(self, model: PPO, demos: list, normalizer: VecNormalize | None) -> None:
        if self.config.warm_start_epochs:
            behaviour_clone(model, demos, self.config.warm_start_epochs, normalizer, self.rng, self.logger)

    def learn(self, model: PPO, steps: int, checkpointer: Checkpointer, normalizer: VecNormalize | None) -> None:
        self.trainer.train(steps, callback=lambda _: checkpointer.maybe_save(model, normalizer, self.reward_net))
