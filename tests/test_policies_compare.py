"""``watchdemo compare``: several real runs evaluated on the same goals, one table, its Markdown and plot."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_policies_cli import one_line_error

from watchdemo.cli import main
from watchdemo.envs.goals import goal_set
from watchdemo.policies.compare import run_names
from watchdemo.policies.config import TrainConfig
from watchdemo.policies.demos import load_demonstrations
from watchdemo.policies.evaluate import evaluate
from watchdemo.policies.train import train


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("runs")
    train(TrainConfig(algo="scripted"), None, folder / "expert")
    train(TrainConfig(algo="promp"), load_demonstrations("virtual"), folder / "promp")
    return folder / "expert", folder / "promp"


def test_compare_prints_one_row_per_run_and_writes_markdown_a_plot_and_json(two_runs, tmp_path, capsys):
    expert, promp = two_runs
    assert main(["compare", str(expert), str(promp), "--goals", "between", "--goal", "0.45,0.1,0.42",
                 "--demos", "virtual", "--out", str(tmp_path), "--json"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    summaries = json.loads(lines[-1])
    assert [s["name"] for s in summaries] == ["expert", "promp"] and [s["algo"] for s in summaries] == ["scripted", "promp"]
    assert all(s["n_goals"] == 5 and s["goals"] == "between+1 given goal" and s["demos"] == "virtual" for s in summaries)
    # The same figures as evaluating the run alone on those goals.
    goals = np.vstack([goal_set("between"), [0.45, 0.1, 0.42]])
    alone = evaluate(promp, goals, demos="virtual").summary()
    for key in ("success_rate", "placement_error_cm_median", "dtw_demos", "dtw_virtual", "jerk_mean"):
        assert summaries[1][key] == pytest.approx(alone[key])
    assert lines[0].split()[:4] == ["run", "algo", "success", "median"] and lines[2].startswith("expert ")
    assert f"{summaries[0]['success_rate']:.0%}" in lines[2] and f"{summaries[1]['jerk_mean']:.1f}" in lines[3]
    table = (tmp_path / "compare.md").read_text()
    assert "| expert | scripted |" in table and "| promp | promp |" in table and "between+1 given goal (5)" in table
    assert json.loads((tmp_path / "compare.json").read_text()) == summaries
    assert (tmp_path / "compare.png").stat().st_size > 10_000
    # Human-likeness: the ProMP follows the demos, the expert's via-point path does not.
    assert summaries[1]["dtw_demos"] < summaries[0]["dtw_demos"]


def test_compare_refuses_a_folder_that_is_no_run_before_evaluating(two_runs, tmp_path, capsys):
    assert "not a training run" in one_line_error(capsys, ["compare", str(two_runs[0]), str(tmp_path), "--goals", "between"])


def test_runs_that_share_a_name_are_named_by_their_paths(tmp_path):
    assert run_names([tmp_path / "a" / "gail", tmp_path / "b" / "gail", tmp_path / "bc"]) == [
        str(tmp_path / "a" / "gail"), str(tmp_path / "b" / "gail"), "bc"]
