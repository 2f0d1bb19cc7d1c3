"""Built-in demo sets and goal relabelling, replayed in the real MuJoCo env."""

from __future__ import annotations

import numpy as np

from watchdemo.envs.goals import START_POSITION, goal_set
from watchdemo.policies import layout
from watchdemo.policies.augment import (
    bend_path,
    hindsight,
    release_path,
    shifted_copies,
)
from watchdemo.policies.demos import load_demonstrations


def test_builtin_sets_reach_the_six_demo_goals_with_fixed_length():
    for name in ("scripted", "virtual"):
        demos = load_demonstrations(name)
        assert len(demos.trajectories) == 6
        np.testing.assert_allclose(demos.goals, goal_set("demo"))
        for trajectory in demos.trajectories:
            assert trajectory.obs.shape == (41, layout.SIZE) and trajectory.acts.shape == (40, 4)
            assert np.linalg.norm(trajectory.obs[0, layout.TOOL] - START_POSITION) < 0.01
        final = np.array([t.obs[-1] for t in demos.trajectories])
        errors = np.linalg.norm(final[:, layout.ACHIEVED] - final[:, layout.DESIRED], axis=1)
        assert np.median(errors) < 0.02
    assert load_demonstrations("scripted").digest == load_demonstrations("scripted").digest


def test_hindsight_relabels_the_goal_to_where_the_cube_came_to_rest():
    demos = load_demonstrations("virtual").trajectories
    for original, relabelled in zip(demos, hindsight(demos)):
        np.testing.assert_array_equal(relabelled.obs[:, layout.DESIRED], np.tile(original.obs[-1, layout.ACHIEVED], (41, 1)))
        np.testing.assert_array_equal(relabelled.obs[:, layout.TOOL], original.obs[:, layout.TOOL])


def test_bend_path_keeps_the_start_and_moves_the_end_by_the_shift():
    path = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    bent = bend_path(path, np.array([0.0, 0.2, 0.0]))
    np.testing.assert_allclose(bent[:, 1], [0.0, 0.1, 0.2])


def test_shifted_copies_place_the_cube_at_their_shifted_goals_from_the_same_start():
    demo = load_demonstrations("scripted").trajectories[1]  # lower board, middle
    copies = shifted_copies([demo], shifts=((0.0, 0.05), (0.03, -0.025)))
    assert len(copies) == 2
    for copy, shift in zip(copies, ((0.0, 0.05), (0.03, -0.025))):
        np.testing.assert_allclose(copy.obs[0, layout.DESIRED], demo.obs[0, layout.DESIRED] + [*shift, 0.0], atol=1e-6)
        np.testing.assert_allclose(copy.obs[0, layout.TOOL], demo.obs[0, layout.TOOL], atol=1e-3)
        assert np.linalg.norm(copy.obs[-1, layout.ACHIEVED] - copy.obs[-1, layout.DESIRED]) < 0.02
        assert len(release_path(copy)) > 5


def test_successful_keeps_only_demos_whose_replay_places_the_cube_cleanly():
    from watchdemo.policies.augment import successful

    demos = load_demonstrations("scripted").trajectories
    assert len(successful(demos)) == len(demos)
    low = demos[0]
    sunk = np.array(low.obs, copy=True)
    sunk[:, layout.TOOL] -= [0.0, 0.0, 0.03]  # carried 3 cm lower: the cube runs into the board's edge
    from imitation.data.types import Trajectory

    kept = successful([Trajectory(obs=sunk, acts=low.acts, infos=None, terminal=True), *demos[1:]])
    assert len(kept) == len(demos) - 1
