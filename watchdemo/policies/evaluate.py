"""Evaluate a trained run on a named goal set: success, placement error, collisions, path shape.

One episode per goal, each reset with its own seed (so perturbed runs are reproducible). How
human-like a path is: the DTW distance (:func:`watchdemo.policies.metrics.dtw_distance`) between
the policy's tool path up to release and the virtual human's own wrist path to the same goal
(a fresh virtual session per goal, subject seed :data:`HUMAN_SEED` + the goal's index).
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import Any

import numpy as np

from watchdemo.policies import metrics
from watchdemo.policies.runs import load_controller, run_config

#: Subject seed of the virtual human whose path each goal's policy path is compared with.
HUMAN_SEED = 500


@dataclasses.dataclass
class GoalResult:
    """The outcome of one episode."""

    goal: np.ndarray  #: (3,) the goal
    success: bool
    placement_error: float  #: metres, cube centre to goal at the episode's end
    collision: bool
    released: bool
    path_length: float  #: metres, tool path up to release
    jerk: float  #: m/s^3, mean over the tool path up to release
    dtw: float  #: metres, DTW distance to the virtual human's path to this goal
    tool_path: np.ndarray  #: (T, 3) tool positions up to release


@dataclasses.dataclass
class Evaluation:
    """Every goal's result and the settings they came from."""

    run: str
    algo: str
    goals: str
    perturb: bool
    results: list[GoalResult]

    def summary(self) -> dict[str, Any]:
        """The headline figures (errors and DTW in cm, rates in [0, 1]) as a JSON-able dict."""
        errors = np.array([r.placement_error for r in self.results]) * 100
        return {
            "run": self.run,
            "algo": self.algo,
            "goals": self.goals,
            "perturb": self.perturb,
            "n_goals": len(self.results),
            "success_rate": float(np.mean([r.success for r in self.results])),
            "placement_error_cm_median": float(np.median(errors)),
            "placement_error_cm_mean": float(np.mean(errors)),
            "collision_rate": float(np.mean([r.collision for r in self.results])),
            "release_rate": float(np.mean([r.released for r in self.results])),
            "path_length_m_mean": float(np.mean([r.path_length for r in self.results])),
            "jerk_mean": float(np.mean([r.jerk for r in self.results])),
            "dtw": float(np.mean([r.dtw for r in self.results]) * 100),
        }


@functools.lru_cache(maxsize=4096)
def _human_path(goal: tuple[float, float, float], seed: int) -> np.ndarray:
    from watchdemo.policies.demos import human_path

    return human_path(np.array(goal), seed)


def path_until_release(episode: Any) -> np.ndarray:
    """The tool path of an episode from its start to the step it let go (all of it if it never did)."""
    released = [i for i, info in enumerate(episode.infos) if info["released"]]
    end = released[0] + 1 if released else len(episode.tool_path)
    return episode.tool_path[:end]


def evaluate(
    run: str | Path, goals: str = "uniform:50", perturb: bool = False, seed: int = 0, goal_seed: int = 0
) -> Evaluation:
    """Run ``run``'s policy once on each goal of set ``goals``.

    Args:
        run: a run folder from ``watchdemo train``.
        goals: ``demo``, ``between`` or ``uniform:N``.
        perturb: action noise and start jitter (:data:`watchdemo.envs.shelf_env.PERTURB_ACTION_NOISE`,
            :data:`~watchdemo.envs.shelf_env.PERTURB_START_JITTER`).
        seed: the first episode's reset seed (goal ``i`` uses ``seed + i``).
        goal_seed: seed of a ``uniform:N`` draw (the default is the benchmark's draw).
    """
    from watchdemo.envs import make_env
    from watchdemo.envs.controllers import run_controller
    from watchdemo.envs.goals import goal_set

    config = run_config(Path(run))
    env = make_env(goals=goals, seed=goal_seed, flatten=False, perturb=perturb)
    controller = load_controller(Path(run), env)
    dt = env.unwrapped.dt
    results = []
    for index, goal in enumerate(goal_set(goals, seed=goal_seed)):
        episode = run_controller(env, controller, goal, seed=seed + index)
        outcome = episode.infos[-1]
        path = path_until_release(episode)
        human = _human_path(tuple(float(v) for v in goal), HUMAN_SEED + index)
        results.append(
            GoalResult(
                goal=np.asarray(goal),
                success=bool(outcome["is_success"]),
                placement_error=float(outcome["placement_error"]),
                collision=bool(outcome["collision"]),
                released=bool(outcome["released"]),
                path_length=metrics.path_length(path),
                jerk=metrics.mean_jerk(path, dt),
                dtw=metrics.dtw_distance(path, human),
                tool_path=path,
            )
        )
    env.close()
    return Evaluation(run=str(run), algo=config.algo, goals=goals, perturb=perturb, results=results)
