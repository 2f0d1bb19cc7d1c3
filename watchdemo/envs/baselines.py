"""Success of the scripted baselines over a goal set: the evidence that the shelf matters."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from watchdemo.envs.controllers import CONTROLLERS, run_controller
from watchdemo.envs.goals import goal_set


def evaluate_baselines(goals: str = "uniform:100", seed: int = 0, progress: bool = True) -> dict[str, dict[str, Any]]:
    """Run each scripted controller once per goal of a set; return its success statistics.

    Args:
        goals: goal set spec (``demo``, ``between``, ``uniform:N``); ``seed`` draws ``uniform:N``.
        seed: seed of the goal draw and of the resets.
        progress: show a tqdm progress bar on stderr.

    Returns:
        For each controller name: ``success_rate``, ``collision_rate``, ``median_placement_error``
        (m) and ``episodes``.
    """
    targets = goal_set(goals, seed=seed)
    env = gym.make("watchdemo/ShelfPlace-v0", goals=goals, goal_seed=seed)
    results: dict[str, dict[str, Any]] = {}
    bar = tqdm(total=len(CONTROLLERS) * len(targets), desc="baselines", unit="episode", disable=not progress)
    for name, make_controller in CONTROLLERS.items():
        controller = make_controller(env)
        outcomes = []
        for index, goal in enumerate(targets):
            outcomes.append(run_controller(env, controller, goal, seed=seed + index).infos[-1])
            bar.update()
        results[name] = {
            "success_rate": float(np.mean([o["is_success"] for o in outcomes])),
            "collision_rate": float(np.mean([o["collision"] for o in outcomes])),
            "median_placement_error": float(np.median([o["placement_error"] for o in outcomes])),
            "episodes": len(outcomes),
        }
    bar.close()
    env.close()
    return results
