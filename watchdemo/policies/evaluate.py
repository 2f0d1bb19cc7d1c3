"""Evaluate a trained run on goals: success, placement error, collisions, path shape, human-likeness.

One episode per goal, each reset with its own seed (so perturbed runs are reproducible); the goals
are a named set, a goal file (:func:`watchdemo.envs.goals.goal_set`) or any ``(N, 3)`` array. Each
result keeps its whole episode (observations, actions, the tool's path), for the files that
``watchdemo eval --out`` writes (:mod:`watchdemo.policies.rollouts`).

How human-like a path is, two ways:

* ``dtw_demos``: the DTW distance to the nearest recorded demo moved onto the episode's start and
  goal (:mod:`watchdemo.policies.likeness`); the demos are the run's own, or any given ones. It
  needs nothing but the demos, so it means the same for a real person's recordings.
* ``dtw_virtual``: the DTW distance to the virtual person's own wrist path to the same goal (a
  fresh virtual session per goal, subject seed :data:`HUMAN_SEED` + the goal's index). It is the
  truth only where the virtual person demonstrated the demos, and reported only there; ``dtw`` in
  the summary is the same figure whatever the demos were, as earlier versions reported it.
"""

from __future__ import annotations

import dataclasses
import functools
import sys
from pathlib import Path
from typing import Any

import numpy as np

from watchdemo.core.errors import UserError
from watchdemo.policies import metrics
from watchdemo.policies.demos import Demonstrations, load_demonstrations
from watchdemo.policies.likeness import DemoReference
from watchdemo.policies.runs import load_controller, read_run, run_config

#: Subject seed of the virtual human whose path each goal's policy path is compared with.
HUMAN_SEED = 500


@dataclasses.dataclass
class GoalResult:
    """The outcome of one episode, and the episode itself."""

    goal: np.ndarray  #: (3,) the goal
    episode: Any  #: the :class:`watchdemo.envs.controllers.Trajectory` (Dict observations)
    success: bool
    placement_error: float  #: metres, cube centre to goal at the episode's end
    collision: bool
    release_step: int | None  #: index of the action that let the cube go (None: never)
    path_length: float  #: metres, tool path up to release
    jerk: float  #: m/s^3, mean over the tool path up to release
    dtw_virtual: float  #: metres, DTW distance to the virtual human's path to this goal
    dtw_demos: float | None  #: metres, DTW distance to the nearest aligned demo (None: no demos)

    @property
    def released(self) -> bool:
        return self.release_step is not None

    @property
    def tool_path(self) -> np.ndarray:
        """``(T, 3)`` tool positions from the start to the step it let go (all of them if it never did)."""
        return self.episode.tool_path[: None if self.release_step is None else self.release_step + 1]


@dataclasses.dataclass
class Evaluation:
    """Every goal's result and the settings they came from."""

    run: str
    algo: str
    goals: str  #: what the goals were: a set's name, a file, "N given goals", joined by "+"
    perturb: bool
    results: list[GoalResult]
    dt: float  #: the env's control period, seconds
    reference: DemoReference | None  #: the demos dtw_demos compares with
    virtual_truth: bool  #: whether the virtual person demonstrated those demos

    def summary(self) -> dict[str, Any]:
        """The headline figures (errors and DTW in cm, rates in [0, 1]) as a JSON-able dict."""
        from watchdemo.policies.generalisation import generalisation

        errors = np.array([r.placement_error for r in self.results]) * 100
        virtual = float(np.mean([r.dtw_virtual for r in self.results]) * 100)
        demos = [r.dtw_demos for r in self.results if r.dtw_demos is not None]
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
            "dtw": virtual,
            "dtw_virtual": virtual if self.virtual_truth else None,
            "dtw_demos": float(np.mean(demos) * 100) if demos else None,
            "demos": None if self.reference is None else self.reference.source,
            **generalisation(self),
        }


@functools.lru_cache(maxsize=4096)
def _human_path(goal: tuple[float, float, float], seed: int) -> np.ndarray:
    from watchdemo.policies.demos import human_path

    return human_path(np.array(goal), seed)


def release_step(episode: Any) -> int | None:
    """Index of the step whose action let the cube go, or None if it never did."""
    return next((i for i, info in enumerate(episode.infos) if info["released"]), None)


def reference_demos(run: Path, demos: str | Demonstrations | None = None) -> tuple[DemoReference | None, bool]:
    """The demos to measure ``dtw_demos`` against (``demos``: loaded, or a demos folder or built-in
    set; else the run's own) and whether the virtual person demonstrated them; (None, False) when
    there are none.

    Raises:
        UserError: ``demos`` is given and cannot be loaded (the run's own, if gone, are skipped
            with a note).
    """
    if isinstance(demos, Demonstrations):
        return DemoReference.of(demos.trajectories, demos.source), demos.virtual_person
    source = demos or read_run(run)["demos"]["source"]
    if not source:
        return None, False
    try:
        loaded = load_demonstrations(source)
    except UserError:
        if demos:
            raise
        print(f"note: the demos of {run} ({source}) are gone: no dtw_demos; give --demos to compare with others",
              file=sys.stderr)
        return None, False
    return DemoReference.of(loaded.trajectories, str(source)), loaded.virtual_person


def evaluate(
    run: str | Path,
    goals: str | np.ndarray = "uniform:50",
    perturb: bool = False,
    seed: int = 0,
    goal_seed: int = 0,
    demos: str | Demonstrations | None = None,
    label: str | None = None,
) -> Evaluation:
    """Run ``run``'s policy once on each goal.

    Args:
        run: a run folder from ``watchdemo train``.
        goals: a goal set (``demo``, ``between``, ``uniform:N``, ``FILE.csv``) or an ``(N, 3)`` array.
        perturb: action noise and start jitter (:data:`watchdemo.envs.shelf_env.PERTURB_ACTION_NOISE`,
            :data:`~watchdemo.envs.shelf_env.PERTURB_START_JITTER`).
        seed: the first episode's reset seed (goal ``i`` uses ``seed + i``).
        goal_seed: seed of a ``uniform:N`` draw (the default is the benchmark's draw).
        demos: demos to measure ``dtw_demos`` against (loaded, or a demos folder or built-in set;
            default: the run's own).
        label: what to call the goals in the summary (default: the set's name, or "N goals").
    """
    from watchdemo.envs import make_env
    from watchdemo.envs.controllers import run_controller
    from watchdemo.envs.goals import goal_set

    run = Path(run)
    config = run_config(run)
    points = goal_set(goals, seed=goal_seed) if isinstance(goals, str) else np.asarray(goals, dtype=float).reshape(-1, 3)
    reference, virtual_truth = reference_demos(run, demos)
    env = make_env(goals="demo", flatten=False, perturb=perturb)  # every reset names its goal
    controller = load_controller(run, env)
    dt = env.unwrapped.dt
    results = []
    for index, goal in enumerate(points):
        episode = run_controller(env, controller, goal, seed=seed + index)
        outcome = episode.infos[-1]
        released = release_step(episode)
        path = episode.tool_path[: None if released is None else released + 1]
        human = _human_path(tuple(float(v) for v in goal), HUMAN_SEED + index)
        results.append(
            GoalResult(
                goal=np.asarray(goal),
                episode=episode,
                success=bool(outcome["is_success"]),
                placement_error=float(outcome["placement_error"]),
                collision=bool(outcome["collision"]),
                release_step=released,
                path_length=metrics.path_length(path),
                jerk=metrics.mean_jerk(path, dt),
                dtw_virtual=metrics.dtw_distance(path, human),
                dtw_demos=None if reference is None else reference.distance(path, goal),
            )
        )
    env.close()
    name = label or (goals if isinstance(goals, str) else f"{len(points)} goals")
    return Evaluation(str(run), config.algo, name, perturb, results, dt, reference, virtual_truth)
