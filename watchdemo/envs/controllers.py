"""Scripted controllers for the shelf-placement env, and a path follower for replaying demos.

A controller maps the env's Dict observation to an action. Two are provided, both
:class:`WaypointController`\\ s that differ only in their plan: the straight line to the goal,
which strikes a board's edge for most goals, and the lift-and-reach via-point path that people make
(rise to the goal's height in front of the shelf, then reach in level with the board).
:func:`follow_path` drives the env along a given tool-point path, one point per control step,
which is how a human demonstration becomes env observations and actions; :class:`PathFollower` does
the same as a controller, for a path planned from each episode's start and goal.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from watchdemo.envs import goals as shelf
from watchdemo.envs.observation import observation_slice

#: A plan turns (start, goal) into the waypoints the tool passes through, last one the release point.
Plan = Callable[[np.ndarray, np.ndarray], np.ndarray]

#: Height above the goal at which the cube is carried in and let go.
CARRY_CLEARANCE = 0.006
#: Gap between the cube's front face and the shelf's front when the via-point path turns inwards.
APPROACH_GAP = 0.03

_TOOL, _ELAPSED = observation_slice("tool"), observation_slice("elapsed_fraction")


def action_towards(tool: np.ndarray, target: np.ndarray, step_length: float, release: bool = False) -> np.ndarray:
    """The action that moves the tool from ``tool`` to ``target`` in one step, as far as speed allows.

    A move too long for one step is shortened along its own direction, so the tool stays on the
    line to the target.
    """
    velocity = (np.asarray(target) - np.asarray(tool)) / step_length
    velocity /= max(1.0, float(np.abs(velocity).max()))
    return np.append(velocity, 1.0 if release else -1.0).astype(np.float32)


def path_action(tool: np.ndarray, path: np.ndarray, step: int, step_length: float, release: bool = True) -> np.ndarray:
    """The action at control step ``step`` of following ``path``, one point per step.

    Each step aims from where the tool is at the path's next point (the last one, once past it),
    so the tool is drawn back onto the path after a disturbance; once the path has run out (step
    ``len(path)``), the cube is let go if ``release``.
    """
    target = path[min(step + 1, len(path) - 1)]
    return action_towards(tool, target, step_length, release=release and step >= len(path))


def straight_line_plan(start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Go straight for the goal (just above it) and let go."""
    return np.array([goal + [0.0, 0.0, CARRY_CLEARANCE]])


def lift_and_reach_plan(start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Lift to the goal's height in front of the shelf, reach in level with the board, let go."""
    carry = goal + [0.0, 0.0, CARRY_CLEARANCE]
    approach = np.array([shelf.SHELF_FRONT_X - shelf.CUBE_HALF - APPROACH_GAP, carry[1], carry[2]])
    return np.array([approach, carry])


class WaypointController:
    """Fly the tool through a plan's waypoints at up to full speed, then release.

    The plan is made from the first observation of each episode (elapsed fraction 0). The tool
    passes an intermediate waypoint once within ``pass_tolerance`` of it (so noisy execution does
    not stall there), and the controller lets go once the tool is within ``tolerance`` of the last
    waypoint, or, failing that, once ``release_fraction`` of the episode has passed, so the cube has
    time to settle.

    Args:
        plan: turns (start, goal) into waypoints.
        step_length: the env's tool travel per step at full speed (``env.unwrapped.step_length``).
        tolerance: distance (m) at which the last waypoint (the release point) counts as reached.
        pass_tolerance: distance (m) at which an intermediate waypoint counts as passed.
        release_fraction: elapsed fraction of the episode at which the cube is let go regardless.
    """

    def __init__(
        self,
        plan: Plan,
        step_length: float,
        tolerance: float = 0.002,
        pass_tolerance: float = 0.01,
        release_fraction: float = 0.8,
    ) -> None:
        self.plan = plan
        self.step_length = step_length
        self.tolerance = tolerance
        self.pass_tolerance = pass_tolerance
        self.release_fraction = release_fraction
        self._waypoints = np.zeros((0, 3))
        self._next = 0

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The action for Dict observation ``obs``."""
        state = obs["observation"]
        tool, elapsed = state[_TOOL].astype(float), float(state[_ELAPSED][0])
        if elapsed == 0.0:
            self._waypoints = self.plan(tool, np.asarray(obs["desired_goal"], dtype=float))
            self._next = 0
        while self._next < len(self._waypoints) and np.linalg.norm(self._waypoints[self._next] - tool) < (
            self.tolerance if self._next == len(self._waypoints) - 1 else self.pass_tolerance
        ):
            self._next += 1
        if self._next == len(self._waypoints) or elapsed >= self.release_fraction:
            return action_towards(tool, tool, self.step_length, release=True)
        return action_towards(tool, self._waypoints[self._next], self.step_length)


def straight_line_controller(env: gym.Env) -> WaypointController:
    """The straight-line baseline for ``env``."""
    return WaypointController(straight_line_plan, env.unwrapped.step_length)


def via_point_controller(env: gym.Env) -> WaypointController:
    """The lift-and-reach scripted expert for ``env``."""
    return WaypointController(lift_and_reach_plan, env.unwrapped.step_length)


class PathFollower:
    """Follow a path planned from each episode's first observation, one point per control step, then let go.

    The learned-path controllers (a ProMP conditioned on the start and goal) are this with their
    own plan; :func:`follow_path` drives a given path the same way.

    Args:
        plan: turns (start, goal) into the ``(T, 3)`` tool path, ``T < horizon``.
        step_length: the env's tool travel per step at full speed (``env.unwrapped.step_length``).
        horizon: the env's episode length in steps (``env.unwrapped.horizon``).
    """

    def __init__(self, plan: Plan, step_length: float, horizon: int) -> None:
        self.plan = plan
        self.step_length = step_length
        self.horizon = horizon
        self._path = np.zeros((1, 3))

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The action for Dict observation ``obs``."""
        state = obs["observation"]
        tool, step = state[_TOOL].astype(float), round(float(state[_ELAPSED][0]) * self.horizon)
        if step == 0:
            self._path = self.plan(tool, np.asarray(obs["desired_goal"], dtype=float))
        return path_action(tool, self._path, step, self.step_length)


#: The scripted baselines by name.
CONTROLLERS: dict[str, Callable[[gym.Env], WaypointController]] = {
    "straight": straight_line_controller,
    "viapoint": via_point_controller,
}


@dataclasses.dataclass
class Trajectory:
    """One episode as the env saw it.

    Attributes:
        obs: ``horizon + 1`` observations (reset's first), stacked: an array for a flattened env,
            a dict of arrays for the Dict env.
        acts: ``(horizon, 4)`` actions taken.
        rews: ``(horizon,)`` rewards.
        infos: the ``horizon`` step infos; the last one tells the outcome.
        tool_path: ``(horizon + 1, 3)`` measured tool positions, reset's first.
        tracking_error: ``(len(path) - 1,)`` distance (m) from each commanded path point to where
            the tool got (empty for episodes not driven by a path).
    """

    obs: Any
    acts: np.ndarray
    rews: np.ndarray
    infos: list[dict[str, Any]]
    tool_path: np.ndarray
    tracking_error: np.ndarray


def _rollout(env: gym.Env, obs: Any, act: Callable[[int, Any], np.ndarray]) -> Trajectory:
    """Run ``env`` from its reset observation ``obs`` to the horizon with ``act(step, obs)``."""
    base = env.unwrapped
    observations, actions, rewards, infos, tool_path = [obs], [], [], [], [base.tool_position]
    for step in range(base.horizon):
        action = act(step, obs)
        obs, reward, _, _, info = env.step(action)
        observations.append(obs)
        actions.append(action)
        rewards.append(reward)
        infos.append(info)
        tool_path.append(base.tool_position)
    if isinstance(observations[0], dict):
        stacked = {key: np.stack([o[key] for o in observations]) for key in observations[0]}
    else:
        stacked = np.stack(observations)
    return Trajectory(
        obs=stacked,
        acts=np.array(actions),
        rews=np.array(rewards),
        infos=infos,
        tool_path=np.array(tool_path),
        tracking_error=np.zeros(0),
    )


def follow_path(
    env: gym.Env,
    path: np.ndarray,
    goal: np.ndarray | None = None,
    release_at_end: bool = True,
    seed: int | None = None,
) -> Trajectory:
    """Drive the tool along ``path``, one point per control step, and run the episode to its horizon.

    The env is reset to start at ``path[0]`` aiming at ``goal``; each later point is the tool's
    target for one step (a per-axis move of at most ``env.unwrapped.step_length`` per step is
    followed closely; longer moves are cut to that). After the last point the tool aims at it for
    one more step to settle, then lets the cube go (if ``release_at_end``; else it keeps aiming
    there), and the arm holds still until the horizon. A path of ``horizon`` points leaves no step
    to let go in.

    Args:
        env: a ShelfPlace env, flattened or not (observations are recorded as it returns them).
        path: ``(T, 3)`` tool-point positions, world frame, ``T <= horizon`` (``T < horizon`` to release).
        goal: the episode's goal; defaults to the path's end.
        release_at_end: let the cube go after the last point.
        seed: seed of the reset.

    Raises:
        ValueError: the path is not ``(T, 3)`` with ``1 <= T <= horizon``, or starts out of reach.
    """
    path = np.asarray(path, dtype=float)
    base = env.unwrapped
    if path.ndim != 2 or path.shape[1] != 3 or not 1 <= len(path) <= base.horizon:
        raise ValueError(f"path must be (T, 3) with 1 <= T <= {base.horizon}, got shape {path.shape}")
    goal = path[-1] if goal is None else np.asarray(goal, dtype=float)
    obs, _ = env.reset(seed=seed, options={"start": path[0], "goal": goal})

    def act(step: int, _obs: Any) -> np.ndarray:
        return path_action(base.tool_position, path, step, base.step_length, release_at_end)

    trajectory = _rollout(env, obs, act)
    trajectory.tracking_error = np.linalg.norm(trajectory.tool_path[1 : len(path)] - path[1:], axis=1)
    return trajectory


def run_controller(
    env: gym.Env, controller: Callable[[dict[str, np.ndarray]], np.ndarray], goal: np.ndarray, seed: int | None = None
) -> Trajectory:
    """Run one episode of ``controller`` on the Dict-observation ``env`` aiming at ``goal``."""
    obs, _ = env.reset(seed=seed, options={"goal": goal})
    return _rollout(env, obs, lambda _step, obs: controller(obs))
