"""The dense task term, the outcome terms, and GAIL whose generator reward adds them.

The demos carry the path's shape (lift over the board edge); a dense task term carries the
precision. The task term is ``-weight * |cube - goal|`` (metres) after every step, computed from
the flattened next observation, so it needs nothing but the observation the learners already see.
With ``axes="xy"`` only the horizontal distance counts (the board the cube lands on sets its
height), meant to stop the pull on the held cube's height that presses it onto the board; measured
worse than ``xyz`` (see ``experiments/learning_task.py``), so ``xyz`` is the default.

The held cube's target is a carry point ``clearance`` above the goal (default 8 mm): aimed at
the goal itself, the policy pressed the held cube onto the board and the palm below the tool
struck it (most of the 63% collisions measured with the old defaults). :class:`OutcomeTerms`
adds a penalty on the step of the first collision and a bonus for success at the horizon: together
with the carry point (and dropping demos whose replay strikes the shelf) they took GAIL from 23%
to 73% success on ``uniform:50`` at 200k steps, with no collisions, and to 92% at 400k steps
(3 seeds; ``experiments/results/learning_task*.md``).

* ``PPO`` on the task term alone: the env's reward replaced by :func:`task_reward_fn` through
  ``imitation``'s ``RewardVecEnvWrapper``.
* GAIL with the task term: :class:`TaskTermGAIL` gives the generator the discriminator's reward
  plus the task term (``imitation``'s ``ForwardWrapper`` around the processed GAIL reward); the
  discriminator itself is trained exactly as in plain GAIL and never sees the term.
"""

from __future__ import annotations

import numpy as np
import torch as th
from imitation.algorithms.adversarial.gail import GAIL, RewardNetFromDiscriminatorLogit
from imitation.rewards import reward_nets
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from watchdemo.policies import layout

#: Axes the task term may measure the distance along.
TASK_AXES = {"xy": 2, "xyz": 3}


def task_term(
    next_obs: np.ndarray | th.Tensor, weight: float, axes: str = "xyz", clearance: float = 0.0
) -> np.ndarray | th.Tensor:
    """``-weight`` times the cube's distance (m) to its target along ``axes``, per row of flattened observations.

    The target is the goal, raised by ``clearance`` (m) while the cube is still held: the held cube
    is pulled to a carry point just above the board, so that it (and the palm below the tool)
    slides in clear of the board instead of being pressed onto it, and drops onto the goal once
    let go.
    """
    count = TASK_AXES[axes]
    target = next_obs[:, layout.DESIRED][:, :count]
    if clearance and count == 3:
        held = next_obs[:, layout.RELEASED] < 0.5
        lift = clearance * held
        if isinstance(next_obs, th.Tensor):
            target = target + th.stack([th.zeros_like(lift), th.zeros_like(lift), lift], dim=1)
        else:
            target = target + np.stack([np.zeros_like(lift), np.zeros_like(lift), lift], axis=1)
    difference = next_obs[:, layout.ACHIEVED][:, :count] - target
    if isinstance(difference, th.Tensor):
        return -weight * th.linalg.norm(difference, dim=1)
    return -weight * np.linalg.norm(difference, axis=1)


def task_reward_fn(weight: float, axes: str = "xyz", clearance: float = 0.0):
    """A ``RewardFn`` (obs, acts, next_obs, dones) -> rewards giving the task term alone."""

    def reward(obs: np.ndarray, acts: np.ndarray, next_obs: np.ndarray, dones: np.ndarray) -> np.ndarray:
        return task_term(next_obs, weight, axes, clearance).astype(np.float32)

    return reward


class TaskTermReward(reward_nets.ForwardWrapper):
    """A reward net's output plus the task term of the next observation."""

    def __init__(self, base: reward_nets.RewardNet, weight: float, axes: str = "xyz", clearance: float = 0.0) -> None:
        super().__init__(base)
        self.weight = weight
        self.axes = axes
        self.clearance = clearance

    def forward(self, state: th.Tensor, action: th.Tensor, next_state: th.Tensor, done: th.Tensor) -> th.Tensor:
        return self.base(state, action, next_state, done) + task_term(next_state, self.weight, self.axes, self.clearance)


class TaskTermGAIL(GAIL):
    """GAIL whose generator is rewarded with the discriminator's reward plus the task term.

    ``task_weight = 0`` is plain GAIL. Only :attr:`reward_train` (what the generator's env is
    wrapped with) changes; discriminator training uses the raw logits as in :class:`GAIL`.
    """

    def __init__(
        self,
        *,
        reward_net: reward_nets.RewardNet,
        task_weight: float,
        task_axes: str = "xyz",
        task_clearance: float = 0.0,
        **kwargs,
    ) -> None:
        processed = RewardNetFromDiscriminatorLogit(reward_net)
        self._generator_reward = (
            TaskTermReward(processed, task_weight, task_axes, task_clearance) if task_weight else processed
        )
        super().__init__(reward_net=reward_net, **kwargs)

    @property
    def reward_train(self) -> reward_nets.RewardNet:
        return self._generator_reward


class OutcomeTerms(VecEnvWrapper):
    """Add the episode's outcome to the learner's reward: ``-collision_penalty`` on the step the arm
    or the cube first strikes the shelf (``info["collision"]`` turns on), ``+success_bonus`` on the
    last step of a successful episode (``info["is_success"]`` at the horizon).

    The dense task term alone cannot tell "slid in over the board" from "pushed through its edge";
    these two terms can. The discriminator never sees them (they wrap the generator's env only).
    """

    def __init__(self, venv: VecEnv, collision_penalty: float, success_bonus: float) -> None:
        super().__init__(venv)
        self.collision_penalty = collision_penalty
        self.success_bonus = success_bonus
        self._collided = np.zeros(venv.num_envs, dtype=bool)

    def reset(self):
        self._collided[:] = False
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        rewards = np.array(rewards, dtype=np.float32, copy=True)
        for i, info in enumerate(infos):
            collided = bool(info.get("collision", False))
            if collided and not self._collided[i]:
                rewards[i] -= self.collision_penalty
            self._collided[i] = collided
            if dones[i]:
                if info.get("is_success", False):
                    rewards[i] += self.success_bonus
                self._collided[i] = False
        return obs, rewards, dones, infos
