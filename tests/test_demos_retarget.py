"""Retargeting into the env and replaying there: true wrist paths of virtual demos in real MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest

from watchdemo.core.placement import Placement
from watchdemo.demos import segment
from watchdemo.demos.retarget import (
    SETTLE_STEPS,
    SPEED_MARGIN,
    EnvTiming,
    anchor,
    release_point,
    resample,
    retarget,
    smooth_path,
    snap_goal,
)
from watchdemo.envs.goals import BOARD_TOPS, CUBE_HALF, START_POSITION, goal_set
from watchdemo.record import protocol
from watchdemo.sim.virtual_human import minimum_jerk_samples
from watchdemo.sim.virtual_session import make_session

TIMING = EnvTiming(period_s=0.1, horizon=40, step_length_m=0.05)


def test_snap_goal_puts_the_cube_on_the_board_it_rests_on():
    np.testing.assert_allclose(snap_goal(np.array([0.47, 0.02, 0.21])), [0.47, 0.02, BOARD_TOPS[0] + CUBE_HALF])
    np.testing.assert_allclose(snap_goal(np.array([0.50, -0.1, 0.36]))[2], BOARD_TOPS[1] + CUBE_HALF)
    assert abs(snap_goal(np.array([0.47, 0.30, 0.40]))[1]) < 0.25  # kept inside the side wall
    assert snap_goal(np.array([0.25, 0.25, 0.08])) is None  # the start position is not on the shelf
    assert snap_goal(np.array([0.47, 0.0, 0.29])) is None  # between the boards


def test_smoothing_is_zero_phase_and_removes_jitter():
    times = np.sort(np.random.default_rng(0).uniform(0.0, 3.0, 360))
    clean = np.zeros((len(times), 3))
    moving = (times > 1.0) & (times < 2.0)
    clean[moving, 0] = minimum_jerk_samples(moving.sum()) * 0.3
    clean[times >= 2.0, 0] = 0.3
    noisy = clean + np.random.default_rng(1).normal(0.0, 0.01, clean.shape)
    grid, smooth = smooth_path(times, noisy)
    truth = np.interp(grid, times - times[0], clean[:, 0])
    half_time = lambda x: grid[np.argmax(x > 0.15)]  # noqa: E731
    assert abs(half_time(smooth[:, 0]) - half_time(truth)) < 0.02  # no lag
    assert np.abs(smooth[:, 0] - truth).mean() < 0.4 * np.abs(noisy[:, 0] - clean[:, 0]).mean()


def test_resample_keeps_to_the_speed_limit_and_the_horizon():
    times = np.linspace(0.0, 1.0, 101)
    fast = np.column_stack([np.linspace(0.0, 0.6, 101), np.zeros(101), np.zeros(101)])  # 0.6 m/s
    path, scale = resample(times, fast, TIMING)
    per_axis = np.abs(np.diff(path, axis=0)).max()
    assert per_axis <= SPEED_MARGIN * TIMING.step_length_m + 1e-9 and scale < 1.0
    slow = np.column_stack([np.linspace(0.0, 0.2, 101), np.zeros(101), np.zeros(101)])
    path, scale = resample(times * 8, slow, TIMING)  # 8 s is longer than the episode allows
    assert len(path) == TIMING.horizon - SETTLE_STEPS + 1 and scale > 1.0


def test_anchor_moves_the_ends_exactly_and_the_middle_smoothly():
    path = np.column_stack([np.linspace(0, 1, 21), np.zeros(21), np.zeros(21)])
    moved = anchor(path, np.array([0.0, 0.1, 0.0]), np.array([1.0, 0.0, 0.2]))
    np.testing.assert_allclose(moved[0], [0.0, 0.1, 0.0])
    np.testing.assert_allclose(moved[-1], [1.0, 0.0, 0.2])
    assert np.abs(np.diff(moved[:, 1:], 2, axis=0)).max() < 0.01


@pytest.fixture(scope="module")
def env():
    from watchdemo.envs import make_env

    env = make_env(goals="demo")
    yield env
    env.close()


def test_true_wrist_paths_retarget_and_replay_onto_their_goals(env):
    from watchdemo.demos.replay import replay

    session = make_session(task="shelf", seed=4, placement=Placement(shoulder=(0.18, 0.12, 0.47), facing_rad=0.1))
    timing = EnvTiming.of(env)
    fields, truth = session.fields, session.truth
    times = protocol.watch_time_s(fields)
    rests = segment.find_rests(fields, times, lambda rows: truth["wrist"][rows], session.placement)
    found = segment.segment_by_motion(rests, times)
    assert len(found.segments) == 6
    successes = 0
    for seg, goal in zip(found.segments, goal_set("demo")):
        rows = slice(seg.start, seg.stop)
        path = retarget(times[rows], truth["wrist"][rows], session.placement, START_POSITION, timing)  # goal from the rest
        assert np.linalg.norm(path.goal - goal) < 0.01  # snapped from where the wrist rested
        np.testing.assert_allclose(path.path[0], START_POSITION)
        np.testing.assert_allclose(path.path[-1], release_point(path.goal))
        assert path.start_correction_m < 0.03 and path.goal_correction_m < 0.02
        placed = session.placement.body_to_world(truth["wrist"][rows])
        assert np.linalg.norm(path.wrist_world - placed, axis=1).mean() < 0.005
        result = replay(env, path.path, path.goal)
        episode = result.trajectory
        assert episode.obs.shape == (timing.horizon + 1, 17) and episode.acts.shape == (timing.horizon, 4)
        assert episode.acts[-1, 3] > 0  # released, then held still
        successes += result.success
        if result.success:
            assert result.placement_error_m < 0.02 and not result.collision
    assert successes >= 5


def test_a_rest_off_the_shelf_gives_no_path():
    times = np.linspace(0.0, 2.0, 200)
    wrist = np.tile([0.0, 0.1, -0.3], (200, 1))  # stays low, by the start
    assert retarget(times, wrist, Placement(), START_POSITION, TIMING) is None
