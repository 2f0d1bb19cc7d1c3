"""PPO on the task term alone (distance to the goal, clearance): the baseline without demos.

It learns the straight line and strikes the board's edge; that is what the demos are for.
"""

from __future__ import annotations

from imitation.rewards.reward_wrapper import RewardVecEnvWrapper
from stable_baselines3 import PPO as SB3PPO
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from watchdemo.policies.learner import CheckpointCallback, Checkpointer, SB3Learner
from watchdemo.policies.rewards import task_reward_fn


class PPO(SB3Learner):
    resumable = True
    rewarded = True

    def policy_env(self, venv: VecEnv, model: SB3PPO, demos: list, done: int) -> VecEnv:
        config = self.config
        return RewardVecEnvWrapper(venv, reward_fn=task_reward_fn(config.task_weight, config.task_axes, config.task_clearance))

    def learn(self, model: SB3PPO, steps: int, checkpointer: Checkpointer, normalizer: VecNormalize | None) -> None:
        model.learn(
            steps,
            callback=CheckpointCallback(checkpointer, normalizer),
            reset_num_timesteps=False,
            progress_bar=True,
            tb_log_name="ppo",
        )
