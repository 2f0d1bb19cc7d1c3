"""The arm's kinematics and IK: UR5 parameters, and tracking accuracy across the workspace."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import watchdemo.envs  # noqa: F401  (registers the env)
from watchdemo.envs import goals as shelf
from watchdemo.envs.controllers import follow_path
from watchdemo.envs.shelf_env import MODEL_PATH, TOOL_ROTATION, WORKSPACE

UR5_DH = [  # (d, a, alpha) of the UR5's public DH table
    (0.089159, 0.0, np.pi / 2),
    (0.0, -0.425, 0.0),
    (0.0, -0.39225, 0.0),
    (0.10915, 0.0, np.pi / 2),
    (0.09465, 0.0, -np.pi / 2),
    (0.0823, 0.0, 0.0),
]


def dh_flange(q: np.ndarray) -> np.ndarray:
    transform = np.eye(4)
    for (d, a, alpha), theta in zip(UR5_DH, q):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        transform = transform @ np.array(
            [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
        )
    return transform


@pytest.fixture(scope="module")
def env():
    env = gym.make("watchdemo/ShelfPlace-v0", goals="demo")
    yield env
    env.close()


def test_arm_model_has_the_ur5_kinematics():
    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    data = mujoco.MjData(model)
    gripper = model.body("gripper").id
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        data.qpos[:6] = q
        mujoco.mj_kinematics(model, data)
        expected = dh_flange(q)
        np.testing.assert_allclose(data.xpos[gripper], expected[:3, 3], atol=1e-6)
        np.testing.assert_allclose(data.xmat[gripper].reshape(3, 3)[:, 2], expected[:3, 2], atol=1e-6)
    limits = model.jnt_range[:6]
    np.testing.assert_allclose(limits[[0, 1, 3, 4, 5]], [[-2 * np.pi, 2 * np.pi]] * 5, atol=1e-3)
    np.testing.assert_allclose(limits[2], [-np.pi, np.pi], atol=1e-3)


def lifted_path(start, end, step):
    """Rise to ``end``'s height (plus 3 cm) first, then go across: points at most ``step`` apart per axis."""
    corner = np.array([start[0], start[1], max(start[2], end[2]) + 0.03])
    points = [start]
    for a, b in ((start, corner), (corner, end)):
        count = int(np.ceil(np.abs(b - a).max() / step))
        points += list(a + (b - a) * np.linspace(0, 1, count + 1)[1:, None])
    return np.array(points)


def test_ik_tracks_paths_across_the_workspace_in_front_of_the_shelf(env):
    """Targets over the whole region the tool works in (in front of the shelf, both levels)."""
    base = env.unwrapped
    rng = np.random.default_rng(1)
    low = np.maximum(WORKSPACE[0], [0.31, -0.22, 0.06])
    high = np.array([shelf.SHELF_FRONT_X - shelf.CUBE_SIZE, 0.25, 0.55])
    worst_step, worst_final = 0.0, 0.0
    for target in rng.uniform(low, high, size=(12, 3)):
        path = lifted_path(shelf.START_POSITION, target, 0.8 * base.step_length)[: base.horizon]
        trajectory = follow_path(env, path, release_at_end=False)
        worst_step = max(worst_step, trajectory.tracking_error.max())
        worst_final = max(worst_final, np.linalg.norm(trajectory.tool_path[-1] - path[-1]))
        assert not trajectory.infos[-1]["collision"]
    assert worst_step < 0.004  # each step lands within 4 mm of its point at 0.4 m/s
    assert worst_final < 0.001  # and settles onto the last one


def test_ik_holds_the_gripper_orientation(env):
    base = env.unwrapped
    path = lifted_path(shelf.START_POSITION, np.array([0.36, -0.15, 0.45]), 0.8 * base.step_length)
    follow_path(env, path, release_at_end=False)
    rotation = base.data.site_xmat[base.model.site("tool").id].reshape(3, 3)
    angle = np.degrees(np.arccos(np.clip((np.trace(rotation.T @ TOOL_ROTATION) - 1) / 2, -1, 1)))
    assert angle < 1.0


def minimum_jerk(a: np.ndarray, b: np.ndarray, count: int) -> np.ndarray:
    s = np.linspace(0, 1, count + 1)[1:, None]
    return a + (b - a) * (10 * s**3 - 15 * s**4 + 6 * s**5)


def test_a_human_speed_arc_is_followed_closely_and_places_the_cube(env):
    """A smooth lift-and-reach arc over 2.5 s, as a retargeted wrist path would be."""
    base = env.unwrapped
    goal = np.array([0.47, -0.075, 0.42])
    approach = np.array([shelf.SHELF_FRONT_X - 0.04, goal[1], goal[2] + 0.005])
    arc = minimum_jerk(shelf.START_POSITION, approach, 18)
    arc[:, 2] += 0.04 * np.sin(np.linspace(0, np.pi, 19)[1:])  # bulge upwards on the way
    reach = minimum_jerk(approach, goal + [0.0, 0.0, 0.005], 7)
    path = np.vstack([shelf.START_POSITION, arc, reach])
    trajectory = follow_path(env, path, goal=goal)
    assert trajectory.tracking_error.max() < 0.004
    assert trajectory.infos[-1]["is_success"], trajectory.infos[-1]
    assert trajectory.acts.shape == (base.horizon, 4) and trajectory.obs["observation"].shape == (base.horizon + 1, 11)
    assert np.all(trajectory.acts[len(path) :, 3] > 0) and np.all(trajectory.acts[: len(path), 3] < 0)


def test_follow_path_rejects_malformed_paths(env):
    base = env.unwrapped
    with pytest.raises(ValueError, match=r"path must be \(T, 3\)"):
        follow_path(env, np.zeros((5, 2)))
    with pytest.raises(ValueError, match=r"path must be \(T, 3\)"):
        follow_path(env, np.tile(shelf.START_POSITION, (base.horizon + 1, 1)))
