"""The ShelfPlace env on real MuJoCo: API conformance, seeding, release, success and collisions."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import watchdemo.envs  # noqa: F401  (registers the env)
from watchdemo.envs import goals as shelf
from watchdemo.envs import make_env
from watchdemo.envs.controllers import (
    action_towards,
    follow_path,
    lift_and_reach_plan,
    run_controller,
    straight_line_controller,
    via_point_controller,
)
from watchdemo.envs.observation import flat_names, flat_slice
from watchdemo.policies import layout

UPPER_MIDDLE = np.array([0.47, 0.0, 0.42])
LOWER_LEFT = np.array([0.47, 0.15, 0.17])


@pytest.fixture
def env():
    env = gym.make("watchdemo/ShelfPlace-v0", goals="demo")
    yield env
    env.close()


def hold(env, steps, release=False):
    base = env.unwrapped
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(
            action_towards(base.tool_position, base.tool_position, base.step_length, release=release)
        )
    return obs, reward, terminated, truncated, info


def placing_path(env, goal, release_height=0.006):
    """A via-point path to ``goal`` at one step per point, lifted ``release_height`` above it."""
    base = env.unwrapped
    waypoints = np.vstack([shelf.START_POSITION, lift_and_reach_plan(shelf.START_POSITION, goal)])
    waypoints[-1, 2] = goal[2] + release_height
    points = [waypoints[0]]
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        steps = int(np.ceil(np.abs(b - a).max() / (0.8 * base.step_length)))
        points += list(a + (b - a) * np.linspace(0, 1, steps + 1)[1:, None])
    return np.array(points)


def test_gymnasium_check_env_passes():
    env = gym.make("watchdemo/ShelfPlace-v0", goals="uniform:10").unwrapped
    check_env(env, skip_render_check=True)


def test_spaces_and_every_named_part_of_the_flattened_observation():
    env = make_env(goals="uniform:5", seed=1)
    obs, _ = env.reset(seed=0)
    assert env.action_space.shape == (4,)
    assert obs.shape == env.observation_space.shape == (layout.SIZE,) == (len(flat_names()),)
    base = env.unwrapped
    np.testing.assert_allclose(obs[layout.ACHIEVED], base.cube_position, atol=1e-6)
    np.testing.assert_allclose(obs[layout.DESIRED], base.goal, atol=1e-6)
    np.testing.assert_allclose(obs[layout.TOOL], base.tool_position, atol=1e-6)
    assert obs[layout.RELEASED] == 0.0 and obs[layout.ELAPSED] == 0.0
    assert base.goal.tolist() in shelf.goal_set("uniform:5", seed=1).tolist()
    moved, *_ = env.step(np.array([0.0, 0.0, 1.0, 0.0], dtype=np.float32))  # up, holding on
    assert moved[flat_slice("tool_velocity")][2] > 0.05 and moved[layout.ELAPSED] == pytest.approx(1 / base.horizon)
    np.testing.assert_allclose(moved[flat_slice("cube_velocity")], moved[flat_slice("tool_velocity")], atol=0.05)
    released, *_ = env.step(np.array([0.0, 0.0, 0.0, 1.0], dtype=np.float32))
    assert released[layout.RELEASED] == 1.0 and released[layout.ELAPSED] == pytest.approx(2 / base.horizon)


def test_seeded_resets_and_rollouts_are_reproducible():
    def rollout(seed):
        env = make_env(goals="uniform:50", seed=3, perturb=True)
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        observations = [obs]
        for _ in range(10):
            observations.append(env.step(env.action_space.sample())[0])
        return np.array(observations)

    first, again, other = rollout(5), rollout(5), rollout(6)
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first[0], other[0])  # another seed: another goal or jittered start


def test_goal_set_option_and_reset_options_are_honoured(env):
    goals = [env.reset(seed=s)[0]["desired_goal"] for s in range(30)]
    demo = shelf.goal_set("demo").astype(np.float32)
    assert all(any(np.allclose(g, d) for d in demo) for g in goals)
    assert len({tuple(g) for g in goals}) == 6
    between = gym.make("watchdemo/ShelfPlace-v0", goals="between")
    assert between.reset(seed=0)[0]["desired_goal"].tolist() in shelf.goal_set("between").astype(np.float32).tolist()

    start = np.array([0.30, 0.20, 0.12])
    obs, info = env.reset(options={"goal": UPPER_MIDDLE, "start": start})
    np.testing.assert_allclose(obs["desired_goal"], UPPER_MIDDLE, atol=1e-6)
    np.testing.assert_allclose(env.unwrapped.tool_position, start, atol=1e-4)
    np.testing.assert_allclose(obs["achieved_goal"], start, atol=1e-4)
    assert info == {
        "is_success": False,
        "placement_error": pytest.approx(np.linalg.norm(start - UPPER_MIDDLE), abs=1e-4),
        "collision": False,
        "released": False,
    }
    with pytest.raises(ValueError, match="out of the arm's reach"):
        env.reset(options={"start": [2.0, 0.0, 0.5]})


def test_fixed_horizon_without_early_termination(env):
    env.reset(seed=0, options={"goal": UPPER_MIDDLE})
    base = env.unwrapped
    flags = [env.step(action_towards(base.tool_position, base.tool_position, base.step_length, release=True))[2:4]
             for _ in range(base.horizon)]
    assert base.horizon == 40
    assert [terminated for terminated, _ in flags] == [False] * base.horizon
    assert [truncated for _, truncated in flags] == [False] * (base.horizon - 1) + [True]


def test_velocity_actions_move_the_tool_at_the_stated_speed(env):
    env.reset(seed=0)
    base = env.unwrapped
    action = np.array([0.0, -1.0, 0.5, -1.0])
    env.step(action)  # from rest the servos lag a little
    before = base.tool_position
    env.step(action)
    moved = base.tool_position - before
    np.testing.assert_allclose(moved, [0.0, -base.step_length, 0.5 * base.step_length], atol=0.003)
    np.testing.assert_allclose(base.cube_position, base.tool_position, atol=0.005)  # held (the weld gives a little)


def test_via_point_expert_places_every_demo_and_between_goal(env):
    controller = via_point_controller(env)
    for goal in np.vstack([shelf.goal_set("demo"), shelf.goal_set("between")]):
        info = run_controller(env, controller, goal, seed=0).infos[-1]
        assert info["is_success"] and not info["collision"], (goal, info)
        assert info["placement_error"] < 0.005


def test_straight_line_strikes_the_shelf_and_fails(env):
    trajectory = run_controller(env, straight_line_controller(env), LOWER_LEFT, seed=0)
    collided = [info["collision"] for info in trajectory.infos]
    assert collided[-1] and not trajectory.infos[-1]["is_success"]
    first = collided.index(True)
    assert all(collided[first:])  # sticky
    # it struck the lower board's front edge, below the board's top, on the way in
    tool_at_hit = trajectory.tool_path[first + 1]
    assert tool_at_hit[0] < shelf.SHELF_FRONT_X + shelf.CUBE_SIZE
    assert tool_at_hit[2] - shelf.CUBE_HALF < shelf.BOARD_TOPS[0]


def test_arm_striking_the_shelf_counts_as_collision(env):
    """Only the gripper's palm can touch the wall here: the cube passes beside it."""
    start = np.array([0.30, shelf.SHELF_HALF_WIDTH + shelf.CUBE_HALF + 0.006, 0.30])
    env.reset(seed=0, options={"start": start, "goal": UPPER_MIDDLE})
    base = env.unwrapped
    infos = []
    for _ in range(8):
        infos.append(env.step(np.array([1.0, 0.0, 0.0, -1.0]))[4])
        assert base.cube_position[1] - shelf.CUBE_HALF > shelf.SHELF_HALF_WIDTH
    assert infos[-1]["collision"] and not infos[0]["collision"]


def test_setting_the_cube_down_on_the_board_is_no_collision(env):
    trajectory = follow_path(env, placing_path(env, LOWER_LEFT, release_height=-0.002))
    assert not trajectory.infos[-1]["collision"]
    assert trajectory.infos[-1]["is_success"]


def test_release_is_irreversible_and_the_arm_then_holds_still(env):
    trajectory = follow_path(env, placing_path(env, UPPER_MIDDLE))
    assert trajectory.infos[-1]["released"] and trajectory.infos[-1]["is_success"]
    base = env.unwrapped
    tool, cube = base.tool_position, base.cube_position
    env.reset(seed=0)  # a fresh episode grasps again
    assert not base.released
    trajectory = follow_path(env, placing_path(env, UPPER_MIDDLE))
    # after release, neither moving nor "un-releasing" does anything to the arm or the cube
    obs, _, _, _, info = env.step(np.array([-1.0, 1.0, -1.0, -1.0]))
    assert info["released"] and obs["observation"][9] == 1.0
    np.testing.assert_allclose(base.tool_position, tool, atol=1e-3)
    np.testing.assert_allclose(base.cube_position, cube, atol=1e-3)


def test_success_needs_release_the_right_board_and_rest(env):
    # carried to the goal but never let go: not a success
    trajectory = follow_path(env, placing_path(env, UPPER_MIDDLE), release_at_end=False)
    final = trajectory.infos[-1]
    assert final["placement_error"] < 0.01 and not final["released"] and not final["is_success"]
    # let go at the lower board while the goal is on the upper one, right above: not a success
    lower = UPPER_MIDDLE - [0.0, 0.0, shelf.BOARD_TOPS[1] - shelf.BOARD_TOPS[0]]
    trajectory = follow_path(env, placing_path(env, lower), goal=UPPER_MIDDLE)
    assert trajectory.infos[-1]["released"] and not trajectory.infos[-1]["is_success"]
    # dropped from high above the goal: the cube falls onto the board, but not at rest right after release
    env.reset(seed=0, options={"goal": LOWER_LEFT})
    trajectory = follow_path(env, placing_path(env, LOWER_LEFT, release_height=0.1)[:-1], goal=LOWER_LEFT)
    falling = [info["is_success"] for info in trajectory.infos]
    assert not falling[len(trajectory.tracking_error)]


def test_compute_reward_is_vectorised_dense_and_sparse():
    dense = gym.make("watchdemo/ShelfPlace-v0").unwrapped
    sparse = gym.make("watchdemo/ShelfPlace-v0", reward_type="sparse").unwrapped
    achieved = np.zeros((5, 3))
    desired = np.column_stack([np.linspace(0, 0.04, 5), np.zeros(5), np.zeros(5)])
    np.testing.assert_allclose(dense.compute_reward(achieved, desired, {}), -desired[:, 0], rtol=1e-6)
    np.testing.assert_array_equal(sparse.compute_reward(achieved, desired, {}), [0, 0, -0, -1, -1])
    obs, _ = dense.reset(seed=0)
    _, reward, _, _, _ = dense.step(np.zeros(4))
    assert reward == pytest.approx(-np.linalg.norm(dense.cube_position - dense.goal), abs=1e-5)


def test_perturbed_env_jitters_the_start_and_noises_actions():
    env = make_env(goals="demo", flatten=False, perturb=True)
    starts = np.array([env.reset(seed=s)[0]["observation"][:3] for s in range(5)])
    offsets = starts - shelf.START_POSITION
    assert np.all(np.abs(offsets) <= 0.05 + 1e-4) and np.abs(offsets).max() > 0.01
    env.reset(seed=0)
    before = env.unwrapped.tool_position
    env.step(np.zeros(4))
    assert np.linalg.norm(env.unwrapped.tool_position - before) > 1e-3  # zero action, yet it moved


def test_rgb_array_rendering_shows_the_scene():
    env = gym.make("watchdemo/ShelfPlace-v0", render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    image = env.render()
    env.close()
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8
    assert image.std() > 10  # not a blank frame


def test_training_can_meet_the_perturbed_setting_in_a_share_of_its_episodes():
    from watchdemo.envs.shelf_env import PERTURB_ACTION_NOISE, make_env

    env = make_env(goals="uniform:20", perturb_share=0.5)
    inner = env.unwrapped
    env.reset(seed=3)
    seen = []
    for _ in range(200):
        env.reset()
        seen.append(inner.action_noise)
    assert set(seen) == {0.0, PERTURB_ACTION_NOISE} and 0.35 < np.mean(np.array(seen) > 0) < 0.65
    again = make_env(goals="uniform:20", perturb_share=0.5)
    again.reset(seed=3)
    assert [again.reset() is not None and again.unwrapped.action_noise for _ in range(200)] == seen  # seeded
    assert make_env(goals="uniform:20").unwrapped.action_noise == 0.0
