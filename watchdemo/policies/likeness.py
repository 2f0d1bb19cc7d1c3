"""How human-like a policy's path is, measured against the recorded demos themselves.

A real recording has no "true" human path to a new goal, so the reference is the demos: each
demo's tool path up to its release is moved onto the episode's start and goal (its two ends
shifted there, the offsets blended in along the path with minimum-jerk weights, as retargeting
anchors a demo: :func:`watchdemo.demos.retarget.anchor`), and the policy's path is compared with
the nearest of them by DTW (:func:`watchdemo.policies.metrics.dtw_distance`). The demo keeps its
own release height above its goal, so a path that lets go where people did is not penalised.

A ProMP conditioned on the same start and goal would be another reference, but the ProMP
learner (:mod:`watchdemo.policies.promp`) follows exactly that path, so it would score itself;
the aligned demos favour no learner.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from watchdemo.demos.retarget import anchor
from watchdemo.policies import layout
from watchdemo.policies.augment import release_path
from watchdemo.policies.metrics import dtw_distance


@dataclasses.dataclass(frozen=True)
class DemoReference:
    """The demos' tool paths (up to release) and goals, to compare policy paths with."""

    paths: tuple[np.ndarray, ...]
    goals: np.ndarray  #: ``(N, 3)``
    source: str  #: where the demos came from (a demos folder or a built-in set)

    @classmethod
    def of(cls, trajectories: list, source: str) -> DemoReference:
        """The reference of ``imitation`` demo trajectories (flattened observations)."""
        paths = tuple(release_path(t) for t in trajectories)
        goals = np.array([t.obs[0, layout.DESIRED] for t in trajectories], dtype=float).reshape(-1, 3)
        return cls(paths, goals, source)

    def aligned(self, start: np.ndarray, goal: np.ndarray) -> list[np.ndarray]:
        """Every demo path moved onto ``start`` and ``goal`` (its release offset above its goal kept)."""
        return [
            anchor(path, np.asarray(start, float), path[-1] + np.asarray(goal, float) - demo_goal)
            for path, demo_goal in zip(self.paths, self.goals)
        ]

    def distance(self, path: np.ndarray, goal: np.ndarray) -> float:
        """DTW distance (m) of ``path`` (from its start to its release) to the nearest aligned demo."""
        return min(dtw_distance(path, demo) for demo in self.aligned(path[0], goal))
