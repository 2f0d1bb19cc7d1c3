"""Goal relabelling of demonstrations: more goals from the same six paths.

Six demos show the discriminator six goals; the policy must place the cube at goals in between.
Two relabellings help (each an explicit training option, see :class:`TrainConfig`):

* ``hindsight``: each demo's goal becomes where its cube actually came to rest, so observation and
  goal agree even where the human (or the pose model) missed the target by a few centimetres.
* ``shift``: copies of each demo whose path is bent towards a shifted goal. The offset grows with
  the distance travelled along the path (zero at the start, the full shift at the release point),
  so every copy starts where the robot starts and keeps the demo's lift-and-reach shape. Each copy
  is replayed in the env and kept only if it places the cube without striking the shelf.
"""

from __future__ import annotations

import numpy as np

from watchdemo.policies import layout
from watchdemo.policies.demos import to_imitation

#: Default shifts (dx, dy) in metres of the ``shift`` relabelling: a 3 x 5 grid around each demo
#: goal (less the demo itself) that, with the six demo goals, covers the ``uniform`` goal region.
DEFAULT_SHIFTS = tuple(
    (dx, dy) for dx in (-0.03, 0.0, 0.03) for dy in (-0.05, -0.025, 0.0, 0.025, 0.05) if (dx, dy) != (0.0, 0.0)
)


def hindsight(trajectories: list) -> list:
    """Copies of ``trajectories`` whose goal is the cube's final position."""
    from imitation.data.types import Trajectory

    relabelled = []
    for trajectory in trajectories:
        obs = np.array(trajectory.obs, copy=True)
        obs[:, layout.DESIRED] = obs[-1, layout.ACHIEVED]
        relabelled.append(Trajectory(obs=obs, acts=trajectory.acts, infos=None, terminal=True))
    return relabelled


def bend_path(path: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """``path`` with an offset growing from 0 at its start to ``shift`` at its end, by arc length."""
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    progress = np.concatenate([[0.0], np.cumsum(steps)])
    progress = progress / progress[-1] if progress[-1] > 0 else np.linspace(0.0, 1.0, len(path))
    return path + progress[:, None] * np.asarray(shift)[None, :]


def release_path(trajectory) -> np.ndarray:
    """The tool path of a demo up to the step it let the cube go (the whole path if it never did)."""
    released = np.flatnonzero(trajectory.obs[:, layout.RELEASED] > 0.5)
    end = released[0] if len(released) else len(trajectory.obs)
    return np.asarray(trajectory.obs[:end, layout.TOOL], dtype=float)


def shifted_copies(trajectories: list, shifts=DEFAULT_SHIFTS, lift: float = 0.0) -> list:
    """Replayed copies of each demo bent towards its goal + (dx, dy, 0), successful ones only.

    With ``lift`` (m), each copy's path is also raised by up to ``lift`` (growing along it, like
    the shift), and a copy of each demo with no shift but that lift is added: the cube is carried
    in higher above the board and dropped that far onto its goal (the goal stays on the board).
    """
    from watchdemo.envs import make_env
    from watchdemo.envs.controllers import follow_path

    env = make_env(flatten=True)
    copies = []
    for trajectory in trajectories:
        path, goal = release_path(trajectory), np.asarray(trajectory.obs[0, layout.DESIRED], dtype=float)
        for dx, dy in (*shifts, *(((0.0, 0.0),) if lift else ())):
            shift = np.array([dx, dy, 0.0])
            episode = follow_path(env, bend_path(path, shift + [0.0, 0.0, lift]), goal=goal + shift)
            if episode.infos[-1]["is_success"]:
                copies.append(to_imitation(episode))
    env.close()
    return copies


def relabel(trajectories: list, mode: str, lift: float = 0.0) -> list:
    """Apply relabelling ``mode`` (``none``, ``hindsight``, ``shift`` or ``hindsight+shift``).

    ``lift`` raises the shifted copies' paths (see :func:`shifted_copies`).
    """
    if mode not in RELABEL_MODES:
        raise ValueError(f"relabel mode must be one of {RELABEL_MODES}, not {mode!r}")
    if "hindsight" in mode:
        trajectories = hindsight(trajectories)
    if "shift" in mode:
        trajectories = successful(trajectories) + shifted_copies(trajectories, lift=lift)
    return list(trajectories)


def successful(trajectories: list) -> list:
    """The demos that, replayed in the env, place the cube without striking the shelf.

    A demo whose replay strikes a board (a human path carried a few millimetres too low) teaches
    the discriminator that grazing the board is expert-like; the shifted copies are filtered the
    same way. If none succeeds, all are kept (there is nothing else to learn from).
    """
    from watchdemo.envs import make_env
    from watchdemo.envs.controllers import follow_path

    env = make_env(flatten=True)
    kept = []
    for trajectory in trajectories:
        goal = np.asarray(trajectory.obs[0, layout.DESIRED], dtype=float)
        episode = follow_path(env, release_path(trajectory), goal=goal)
        if episode.infos[-1]["is_success"]:
            kept.append(trajectory)
    env.close()
    return kept or list(trajectories)


#: The relabelling modes :func:`relabel` knows.
RELABEL_MODES = ("none", "hindsight", "shift", "hindsight+shift")
