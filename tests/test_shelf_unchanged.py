"""The shelf env behaves as before its arm moved into the shared ``ur5_gripper.xml``, to 1e-9.

``tests/data/shelf_rollout_before_arm_include.npz`` holds the full physics state (``qpos``,
``qvel``, ``ctrl``) after every step of two fixed-seed rollouts, recorded from the shelf model as
it was when the arm was written out in ``shelf_place.xml``: one of the via-point expert placing a
cube (contacts, the release), one of seeded random actions in the perturbed setting.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from watchdemo.envs.controllers import via_point_controller
from watchdemo.envs.shelf_env import ShelfPlaceEnv

RECORDED = Path(__file__).with_name("data") / "shelf_rollout_before_arm_include.npz"


def _state(env: ShelfPlaceEnv) -> np.ndarray:
    data = env.data
    return np.concatenate([data.qpos, data.qvel, data.ctrl])


def shelf_rollout_states() -> dict[str, np.ndarray]:
    """Physics states of the expert rollout and the random-action rollout, one row per step."""
    expert_env = ShelfPlaceEnv(goals="demo")
    controller = via_point_controller(expert_env)
    obs, _ = expert_env.reset(seed=0, options={"goal": np.array([0.47, 0.15, 0.42])})
    expert = [_state(expert_env)]
    for _ in range(expert_env.horizon):
        obs, *_ = expert_env.step(controller(obs))
        expert.append(_state(expert_env))

    random_env = ShelfPlaceEnv(goals="uniform:50", goal_seed=3, action_noise=0.1, start_jitter=0.05)
    random_env.action_space.seed(5)
    random_env.reset(seed=5)
    shaken = [_state(random_env)]
    for _ in range(random_env.horizon):
        random_env.step(random_env.action_space.sample())
        shaken.append(_state(random_env))
    return {"expert": np.array(expert), "random": np.array(shaken)}


def test_shelf_rollouts_match_those_recorded_before_the_arm_was_shared():
    recorded = np.load(RECORDED)
    now = shelf_rollout_states()
    # Bit for bit on a quiet machine; once, in CI on a busy shared one, the expert's states differed
    # by 3e-11 (the order of a sum in linear algebra). Any change to the model moves them by far more.
    for name in ("expert", "random"):
        np.testing.assert_allclose(now[name], recorded[name], rtol=0, atol=1e-9, err_msg=name)
