"""The ProMP learner: fitted to real demos, conditioned on a start and goal, run closed loop in the real env.

The run folder holds JSON only; a crafted or pickled promp.json is refused before anything runs.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_policies_cli import one_line_error
from test_run_files import plant

from watchdemo.cli import main
from watchdemo.envs.goals import START_POSITION
from watchdemo.policies import runs
from watchdemo.policies.demos import load_demonstrations
from watchdemo.policies.evaluate import evaluate
from watchdemo.policies.promp import PROMP_FILE, ShelfProMP


@pytest.fixture(scope="module")
def promp_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "promp"
    assert main(["train", "--algo", "promp", "--demos", "virtual", "--out", str(run)]) == 0
    return run


def test_a_promp_run_is_json_only_and_says_what_it_fitted(promp_run):
    assert sorted(p.name for p in promp_run.iterdir()) == [runs.CONFIG, PROMP_FILE, runs.SUMMARY]
    saved = json.loads((promp_run / PROMP_FILE).read_text())
    assert saved["weights_per_axis"] == 10 and len(saved["weight_mean"]) == 30
    assert saved["pace"][0] == 0.0 and saved["pace"][-1] == pytest.approx(1.0)
    summary = json.loads((promp_run / runs.SUMMARY).read_text())
    assert summary["demos_used"] == 6 and summary["path_steps"] == len(saved["pace"]) < 40


def test_the_conditioned_path_runs_from_the_start_to_the_goals_release_point():
    demos = load_demonstrations("virtual").trajectories
    promp = ShelfProMP.fit(demos, weights_per_axis=10, horizon=40)
    start, goal = START_POSITION + [0.03, -0.04, 0.02], np.array([0.45, 0.1, 0.42])  # neither demonstrated
    path = promp.path(start, goal)
    assert path.shape == (len(promp.pace), 3)
    np.testing.assert_allclose(path[0], start, atol=0.005)
    np.testing.assert_allclose(path[-1], goal + promp.release_offset, atol=0.005)
    assert np.linalg.norm(promp.release_offset) < 0.02  # the demos let go at their goals
    # Conditioning moves the path: another goal, another path, from the same start.
    other = promp.path(start, np.array([0.45, -0.1, 0.17]))
    assert np.linalg.norm(other[len(other) // 2] - path[len(path) // 2]) > 0.05


def test_promp_places_cubes_on_unseen_goals_closed_loop(promp_run):
    summary = evaluate(promp_run, "uniform:20").summary()
    assert summary["algo"] == "promp" and summary["success_rate"] >= 0.6
    assert summary["placement_error_cm_median"] < 1.0
    # Its paths are the demos' shape: close to them and to the person who made them.
    assert summary["dtw_demos"] < 3.0 and summary["dtw_virtual"] < 3.0


def test_a_crafted_or_pickled_promp_file_is_refused_in_one_line(promp_run, tmp_path, capsys):
    import shutil

    crafted = tmp_path / "crafted"
    shutil.copytree(promp_run, crafted)
    saved = json.loads((crafted / PROMP_FILE).read_text())
    (crafted / PROMP_FILE).write_text(json.dumps({**saved, "weight_mean": saved["weight_mean"][:-1]}))
    assert "not a watchdemo ProMP" in one_line_error(capsys, ["eval", "--policy", str(crafted), "--goals", "between"])
    marker = tmp_path / "ran"
    plant(crafted / PROMP_FILE, marker)
    assert "cannot read" in one_line_error(capsys, ["eval", "--policy", str(crafted), "--goals", "between"])
    assert not marker.exists()


def test_promp_needs_demos(tmp_path, capsys):
    assert "give --demos" in one_line_error(capsys, ["train", "--algo", "promp", "--out", str(tmp_path / "p")])
