"""Evaluation on the real env: the scripted expert as a known-good policy, path metrics, the CLI's JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest

from watchdemo.cli import main
from watchdemo.policies import metrics
from watchdemo.policies.config import TrainConfig
from watchdemo.policies.evaluate import evaluate
from watchdemo.policies.train import train

SUMMARY_KEYS = {
    "run", "algo", "goals", "perturb", "n_goals", "success_rate", "placement_error_cm_median",
    "placement_error_cm_mean", "collision_rate", "release_rate", "path_length_m_mean", "jerk_mean", "dtw",
    "dtw_virtual", "dtw_demos", "demos", "success_by_region", "n_outside_hull", "success_rate_inside_hull",
    "success_rate_outside_hull",
}


@pytest.fixture(scope="module")
def scripted_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "scripted"
    train(TrainConfig(algo="scripted"), None, run)
    return run


def test_the_scripted_expert_places_every_between_goal_without_collisions(scripted_run):
    evaluation = evaluate(scripted_run, "between")
    summary = evaluation.summary()
    assert set(summary) == SUMMARY_KEYS
    assert summary["n_goals"] == 4 and summary["success_rate"] == 1.0 and summary["collision_rate"] == 0.0
    assert summary["placement_error_cm_median"] < 1.0
    # Its lift-and-reach path is human-like to within several centimetres, and about half a metre long.
    assert 0.5 < summary["dtw"] < 12 and 0.3 < summary["path_length_m_mean"] < 0.8
    for result in evaluation.results:
        assert np.linalg.norm(result.tool_path[-1] - result.goal) < 0.03  # the path ends where it lets go


def test_a_perturbed_evaluation_differs_and_is_reproducible(scripted_run):
    clean = evaluate(scripted_run, "uniform:5")
    first, second = evaluate(scripted_run, "uniform:5", perturb=True), evaluate(scripted_run, "uniform:5", perturb=True)
    assert [r.placement_error for r in first.results] == [r.placement_error for r in second.results]
    assert [r.placement_error for r in first.results] != [r.placement_error for r in clean.results]


def test_dtw_is_zero_for_the_same_path_the_offset_for_a_shifted_one_and_ignores_speed():
    t = np.linspace(0, 1, 30)[:, None]
    path = np.hstack([t, np.sin(3 * t), t**2])
    assert metrics.dtw_distance(path, path) == pytest.approx(0.0, abs=1e-9)
    # A 5 cm offset: at most 5 cm (the diagonal alignment), a little less where warping helps.
    assert 0.04 < metrics.dtw_distance(path, path + [0.0, 0.0, 0.05]) <= 0.05 + 1e-9
    slow = np.hstack([t**3, np.sin(3 * t**3), t**6])  # same curve, travelled at another speed
    assert metrics.dtw_distance(path, slow) < 0.01


def test_path_length_and_jerk_of_a_constant_velocity_line():
    line = np.outer(np.arange(11), [0.03, 0.04, 0.0])
    assert metrics.path_length(line) == pytest.approx(0.5)
    assert metrics.mean_jerk(line, dt=0.1) == pytest.approx(0.0, abs=1e-9)


def test_eval_cli_prints_one_json_line_last_and_writes_plots_and_a_video(scripted_run, tmp_path, capsys):
    code = main(["eval", "--policy", str(scripted_run), "--goals", "between", "--json",
                 "--plots", str(tmp_path / "plots"), "--video", str(tmp_path / "v.gif")])
    assert code == 0
    lines = capsys.readouterr().out.strip().splitlines()
    summary = json.loads(lines[-1])
    assert set(summary) == SUMMARY_KEYS and summary["success_rate"] == 1.0
    assert (tmp_path / "plots" / "paths.png").stat().st_size > 10_000
    assert (tmp_path / "plots" / "errors.png").stat().st_size > 10_000
    assert (tmp_path / "plots" / "regions.png").stat().st_size > 10_000
    from PIL import Image

    with Image.open(tmp_path / "v.gif") as gif:
        assert gif.n_frames > 20 and gif.size == (320, 240)  # (still frames are merged)


def test_the_task_term_is_minus_weight_times_distance_and_xy_ignores_height():
    import torch as th

    from watchdemo.policies import layout
    from watchdemo.policies.rewards import task_term

    obs = np.zeros((2, layout.SIZE), dtype=np.float32)
    obs[:, layout.DESIRED] = [0.47, 0.0, 0.17]
    obs[0, layout.ACHIEVED] = [0.47, 0.03, 0.17 + 0.04]  # 3 cm across, 4 cm above
    obs[1, layout.ACHIEVED] = [0.47, 0.0, 0.17]
    np.testing.assert_allclose(task_term(obs, 3.0, "xyz"), [-0.15, 0.0], atol=1e-6)
    np.testing.assert_allclose(task_term(obs, 3.0, "xy"), [-0.09, 0.0], atol=1e-6)
    np.testing.assert_allclose(task_term(th.as_tensor(obs), 3.0, "xy").numpy(), [-0.09, 0.0], atol=1e-6)


def test_the_task_term_aims_the_held_cube_at_the_carry_point_and_the_released_one_at_the_goal():
    import torch as th

    from watchdemo.policies import layout
    from watchdemo.policies.rewards import task_term

    obs = np.zeros((2, layout.SIZE), dtype=np.float32)
    obs[:, layout.DESIRED] = [0.47, 0.0, 0.17]
    obs[:, layout.ACHIEVED] = [0.47, 0.0, 0.18]  # 1 cm above the goal
    obs[1, layout.RELEASED] = 1.0
    np.testing.assert_allclose(task_term(obs, 3.0, "xyz", clearance=0.01), [0.0, -0.03], atol=1e-6)
    np.testing.assert_allclose(task_term(th.as_tensor(obs), 3.0, "xyz", 0.01).numpy(), [0.0, -0.03], atol=1e-6)


def test_outcome_terms_penalise_the_first_collision_once_and_reward_success_at_the_end():
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecEnv

    from watchdemo.policies.rewards import OutcomeTerms

    class Scripted(VecEnv):
        def __init__(self, steps):
            box = gym.spaces.Box(-1.0, 1.0, (1,))
            super().__init__(2, box, box)
            self.steps = iter(steps)

        def reset(self):
            return np.zeros((2, 1))

        def step_async(self, actions):
            pass

        def step_wait(self):
            dones, infos = next(self.steps)
            return np.zeros((2, 1)), np.ones(2, dtype=np.float32), np.array(dones), infos

        def close(self): ...
        def get_attr(self, *a, **k):
            return [None, None]

        def set_attr(self, *a, **k): ...
        def env_method(self, *a, **k): ...
        def env_is_wrapped(self, *a, **k): ...

    free, struck = {"collision": False, "is_success": False}, {"collision": True, "is_success": False}
    steps = [
        ([False, False], [free, struck]),
        ([False, False], [free, struck]),
        ([True, True], [{"collision": False, "is_success": True}, struck]),
    ]
    env = OutcomeTerms(Scripted(steps), collision_penalty=10.0, success_bonus=5.0)
    env.reset()
    rewards = [env.step(np.zeros((2, 4)))[1] for _ in steps]
    np.testing.assert_allclose(rewards, [[1, -9], [1, 1], [6, 1]])


def test_the_demos_hull_is_a_polygon_a_segment_or_a_point_and_goals_off_its_board_are_outside():
    from watchdemo.envs.goals import goal_set
    from watchdemo.policies.generalisation import (
        HULL_TOLERANCE,
        hull_distance,
        outside_hull,
    )

    square = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [0.5, 0.5]])
    np.testing.assert_allclose(hull_distance(np.array([[0.5, 0.2], [2.0, 0.5], [-1.0, -1.0]]), square), [0, 1, np.sqrt(2)])
    line = np.array([[0.47, -0.15], [0.47, 0.0], [0.47, 0.15]])
    np.testing.assert_allclose(hull_distance(np.array([[0.47, 0.1], [0.50, 0.0], [0.47, 0.2]]), line), [0, 0.03, 0.05])
    np.testing.assert_allclose(hull_distance(np.array([[3.0, 4.0]]), np.zeros((2, 2))), [5.0])
    demo = goal_set("demo")
    assert not outside_hull(goal_set("between"), demo).any()  # half-way between demo goals: interpolation
    lower_only = demo[demo[:, 2] < 0.3]
    assert outside_hull(goal_set("between"), lower_only).tolist() == [False, False, True, True]  # no upper demos
    uniform = goal_set("uniform:200")
    off_line = np.abs(uniform[:, 0] - 0.47) > HULL_TOLERANCE
    np.testing.assert_array_equal(outside_hull(uniform, demo)[off_line], True)


def test_eval_reports_success_by_region_and_outside_the_hull(scripted_run):
    summary = evaluate(scripted_run, "uniform:20", demos="scripted").summary()
    regions = summary["success_by_region"]
    assert sum(r["n"] for r in regions) == 20 and {r["board"] for r in regions} == {0, 1}
    placed = sum(r["n"] * r["success_rate"] for r in regions)
    assert placed == pytest.approx(20 * summary["success_rate"])
    assert 0 < summary["n_outside_hull"] < 20
    inside, outside = summary["success_rate_inside_hull"], summary["success_rate_outside_hull"]
    n_out = summary["n_outside_hull"]
    assert (20 - n_out) * inside + n_out * outside == pytest.approx(placed)
