"""Behaviour cloning: the policy network trained to reproduce the demos' actions (``imitation``'s ``bc.BC``).

No environment steps; saved as a PPO policy like every learned run, so all load the same way.
"""

from __future__ import annotations

from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from watchdemo.policies.learner import SB3Learner, behaviour_clone


class BC(SB3Learner):
    needs_demos = True

    def pretrain(self, model: PPO, demos: list, normalizer: VecNormalize | None) -> None:
        behaviour_clone(model, demos, self.config.bc_epochs, normalizer, self.rng, self.logger)

    def fit(self, demos: list, done: int) -> dict:
        summary = super().fit(demos, done)
        return {**summary, "timesteps": 0, "trained_steps": 0}
