"""Demonstrations for the learners: a demos folder built from watch sessions, or a built-in set.

Every learner takes a list of ``imitation`` trajectories of the *flattened* shelf env (obs
``(horizon + 1, 17)``, acts ``(horizon, 4)``, fixed length). They come from one of:

* a folder written by ``watchdemo demos build`` (:func:`watchdemo.demos.dataset.load_demos`):
  the real pipeline, watch -> pose -> retarget -> replay;
* ``scripted``: the via-point expert on the six demo goals (the "scripted expert" demos);
* ``virtual``: the virtual human's own wrist paths to the six demo goals replayed in the env,
  i.e. perfect pose estimation (what the watch pipeline would give with no pose error).

The built-in sets let a new user try training without recording anything, and separate pose
errors from learning errors in the experiments.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from watchdemo.core.errors import UserError
from watchdemo.policies import layout

#: Names of the built-in demo sets.
BUILTIN_SETS = ("scripted", "virtual")
#: Seed of the virtual human who demonstrates the ``virtual`` set.
VIRTUAL_SEED = 0


@dataclasses.dataclass
class Demonstrations:
    """Trajectories to learn from, the goal of each, and where they came from."""

    trajectories: list  #: ``imitation`` trajectories (flattened obs, fixed length) that replayed successfully
    goals: np.ndarray  #: ``(N, 3)`` the goal of each demo
    source: str  #: the folder or built-in name they were loaded from
    #: whether the virtual person demonstrated them (``virtual``, or sessions of the virtual watch
    #: with their truth files), so that its own path to a new goal is the truth to compare with
    virtual_person: bool = False

    @property
    def digest(self) -> str:
        """SHA-256 of the demos' observations and actions: which demos a run saw."""
        from watchdemo.demos.dataset import trajectories_digest

        return trajectories_digest(self.trajectories)


def to_imitation(episode: Any) -> Any:
    """Turn a :class:`watchdemo.envs.controllers.Trajectory` of a flattened env into an imitation one."""
    from imitation.data.types import Trajectory

    return Trajectory(
        obs=np.asarray(episode.obs, dtype=np.float32),
        acts=np.asarray(episode.acts, dtype=np.float32),
        infos=None,
        terminal=True,
    )


def scripted_demos(goals: np.ndarray) -> list:
    """The via-point expert's episodes to ``goals`` on the clean flattened env."""
    from gymnasium.spaces import unflatten

    from watchdemo.envs import make_env
    from watchdemo.envs.controllers import run_controller, via_point_controller

    env = make_env(flatten=True)
    dict_space = env.unwrapped.observation_space
    expert = via_point_controller(env)
    # run_controller hands the controller what the env returns: unflatten it for the expert.
    episodes = [run_controller(env, lambda obs: expert(unflatten(dict_space, obs)), goal) for goal in goals]
    env.close()
    return [to_imitation(episode) for episode in episodes]


def demo_paths(truth: dict, placement: Any, control_hz: float = 10.0) -> list[np.ndarray]:
    """Each demo's true wrist path (env world frame) from a virtual session's truth, at ``control_hz``.

    A path runs from motion onset to the end of the placing hold, as the demo markers do.
    """
    paths = []
    for number in np.unique(truth["demo"][truth["demo"] >= 0]):
        rows = np.flatnonzero(truth["demo"] == number)
        t = truth["t"][rows]
        wrist = placement.body_to_world(truth["wrist"][rows])
        ticks = np.arange(t[0], t[-1], 1.0 / control_hz)
        paths.append(np.column_stack([np.interp(ticks, t, wrist[:, k]) for k in range(3)]))
    return paths


def human_path(goal: np.ndarray, seed: int, control_hz: float = 10.0) -> np.ndarray:
    """The virtual human's (subject ``seed``) wrist path to ``goal``, sampled at ``control_hz``."""
    from watchdemo.sim.virtual_session import make_session

    session = make_session(task="shelf", goals_world=np.atleast_2d(goal), seed=seed, send_calibration=False)
    return demo_paths(session.truth, session.placement, control_hz)[0]


def replay_paths(paths: list[np.ndarray], goals: np.ndarray) -> list:
    """Replay wrist paths as tool paths in the env (cut to fit the horizon), one demo each."""
    from watchdemo.envs import make_env
    from watchdemo.envs.controllers import follow_path

    env = make_env(flatten=True)
    horizon = env.unwrapped.horizon
    demos = [to_imitation(follow_path(env, path[: horizon - 2], goal=goal)) for path, goal in zip(paths, goals)]
    env.close()
    return demos


def virtual_human_demos(goals: np.ndarray, seed: int = VIRTUAL_SEED) -> list:
    """The virtual human's true wrist paths to ``goals`` (one session each) replayed in the env."""
    paths = [human_path(goal, seed=seed * 1000 + number) for number, goal in enumerate(goals)]
    return replay_paths(paths, goals)


def load_demonstrations(spec: str | Path) -> Demonstrations:
    """Load a demos folder (``watchdemo demos build``) or a built-in set (``scripted``, ``virtual``).

    Raises:
        UserError: the spec is neither a built-in name nor a readable demos folder.
    """
    from watchdemo.envs.goals import goal_set

    text = str(spec)
    if text in BUILTIN_SETS:
        goals = goal_set("demo")
        trajectories = scripted_demos(goals) if text == "scripted" else virtual_human_demos(goals)
        return Demonstrations(trajectories, goals, text, virtual_person=text == "virtual")
    folder = Path(text)
    if not (folder / "demos.json").is_file():
        raise UserError(
            f"no demos at {folder}: give a folder made by 'watchdemo demos build' "
            f"(it holds demos.json) or one of the built-in sets {', '.join(BUILTIN_SETS)}"
        )
    try:
        from watchdemo.demos.dataset import load_demos
    except ImportError:
        raise UserError("this installation has no demos stage (watchdemo.demos.dataset); use a built-in set") from None
    demo_set = load_demos(folder)
    trajectories = demo_set.successful()
    if not trajectories:
        raise UserError(f"{folder} holds no demos that replayed onto their goals: record and build better ones")
    goals = np.array([t.obs[0, layout.DESIRED] for t in trajectories], dtype=float)
    sessions = demo_set.manifest.get("sessions", [])
    virtual = bool(sessions) and all(session.get("truth") for session in sessions)
    return Demonstrations(trajectories, goals, str(folder), virtual_person=virtual)
