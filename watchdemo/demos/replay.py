"""Replay retargeted demos in the env: observation-action pairs that obey the env's dynamics.

A human path is only a wish for the robot: the arm tracks it within its speed limits, the cube
is let go at the end and falls onto the board (or strikes its edge). Driving the env along the
path with :func:`watchdemo.envs.controllers.follow_path` records what the robot would really see and
do, so the learners get demonstrations consistent with the env, and each demo's outcome
(success, placement error, collision) tells whether the demo is worth learning from.
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
from imitation.data.types import TrajectoryWithRew

from watchdemo.envs.controllers import follow_path


@dataclasses.dataclass(frozen=True)
class ReplayResult:
    """One demo replayed in the env.

    Attributes:
        trajectory: the episode as ``imitation`` stores it (observations as the env returns them).
        tool_path: ``(horizon + 1, 3)`` measured tool positions.
        success: the env's verdict at the horizon.
        placement_error_m: cube centre to goal at the horizon.
        collision: whether the arm or cube struck the shelf before the release.
        tracking_error_m: largest distance between a commanded path point and the tool.
    """

    trajectory: TrajectoryWithRew
    tool_path: np.ndarray
    success: bool
    placement_error_m: float
    collision: bool
    tracking_error_m: float


def replay(env: gym.Env, path: np.ndarray, goal: np.ndarray, seed: int | None = None) -> ReplayResult:
    """Drive ``env`` along ``path`` (``(T, 3)``, one point per control step), release, run to the horizon."""
    episode = follow_path(env, path, goal=goal, release_at_end=True, seed=seed)
    last = episode.infos[-1]
    trajectory = TrajectoryWithRew(
        obs=np.asarray(episode.obs, dtype=np.float32),
        acts=np.asarray(episode.acts, dtype=np.float32),
        infos=None,
        terminal=True,
        rews=np.asarray(episode.rews, dtype=np.float32),
    )
    return ReplayResult(
        trajectory=trajectory,
        tool_path=episode.tool_path,
        success=bool(last["is_success"]),
        placement_error_m=float(last["placement_error"]),
        collision=bool(last["collision"]),
        tracking_error_m=float(episode.tracking_error.max(initial=0.0)),
    )
