"""The sweep's grid, overrides and table, and the errors a user can cause before any Ray task starts."""

from __future__ import annotations

import pytest

from watchdemo.cli import main
from watchdemo.core.errors import UserError
from watchdemo.sweep.grid import build_grid, evaluation_settings, parse_overrides
from watchdemo.sweep.table import aggregate, markdown

SETTINGS = (("between", False),)
DEMOS = {"virtual": "a" * 64}


def test_the_grid_trains_no_run_twice():
    tasks = build_grid(["scripted", "bc", "ppo", "gail"], [0, 1], DEMOS, [960, 1920], SETTINGS)
    counts = {v: sum(t.variant == v for t in tasks) for v in ("scripted", "bc", "ppo", "gail")}
    assert counts == {"scripted": 1, "bc": 2, "ppo": 4, "gail": 4}  # one seed; seeds; seeds x budgets
    assert len({t.id for t in tasks}) == len(tasks)
    by_variant = {v: next(t for t in tasks if t.variant == v) for v in counts}
    assert by_variant["ppo"].demos is None and by_variant["bc"].timesteps is None
    assert by_variant["bc"].config().algo == "bc" and by_variant["gail"].config().timesteps == 960
    assert [t.seed for t in tasks if t.variant == "gail"] == [0, 1, 0, 1]  # in the order given


def test_a_task_id_changes_with_what_decides_its_result_and_only_with_that():
    (task,) = build_grid(["gail"], [0], DEMOS, [960], SETTINGS)
    (same,) = build_grid(["gail"], [0], DEMOS, [960], SETTINGS)
    assert task.id == same.id and task.id.startswith("gail-virtual-960-seed0-")
    others = [
        build_grid(["gail"], [0], {"virtual": "b" * 64}, [960], SETTINGS),
        build_grid(["gail"], [0], DEMOS, [960], (("between", True),)),
        build_grid(["gail"], [0], DEMOS, [960], SETTINGS, {"n_envs": 4}),
        build_grid(["gail-no-carry"], [0], DEMOS, [960], SETTINGS),
    ]
    assert len({task.id, *(other[0].id for other in others)}) == 5
    (in_a_folder,) = build_grid(["bc"], [3], {"/data/day 1/demos/": "c" * 64}, [960], SETTINGS)
    assert in_a_folder.id.startswith("bc-demos-seed3-")  # the folder's name, no budget: BC takes no env steps


def test_overrides_take_each_fields_type():
    values = parse_overrides(["n_envs=2", "normalize=false", "task_weight=1.5", "relabel=none"])
    assert values == {"n_envs": 2, "normalize": False, "task_weight": 1.5, "relabel": "none"}
    assert type(values["n_envs"]) is int
    for bad in ("n_envs=two", "normalize=maybe", "no_such_field=1", "seed=3", "n_envs"):
        with pytest.raises(UserError, match="--set"):
            parse_overrides([bad])


def test_settings_cross_goal_sets_with_perturbation():
    assert evaluation_settings(["between", "uniform:5"], "both") == (
        ("between", False), ("between", True), ("uniform:5", False), ("uniform:5", True))
    assert evaluation_settings(["between"], "yes") == (("between", True),)
    with pytest.raises(UserError):
        evaluation_settings(["nowhere"], "no")


def test_the_table_gives_mean_and_spread_over_seeds():
    def row(seed, success, goals="between"):
        return {"variant": "bc", "demos": "virtual", "timesteps": None, "seed": seed, "goals": goals, "perturb": False,
                "success_rate": success, "placement_error_cm_median": 2.0 + seed, "collision_rate": 0.0, "dtw": 3.0}

    table = aggregate([row(0, 0.5), row(0, 1.0, "demo"), row(1, 1.0)])
    assert [(e["goals"], e["seeds"]) for e in table] == [("between", 2), ("demo", 1)]
    assert table[0]["success_rate"] == {"mean": 0.75, "std": 0.25}
    assert table[0]["placement_error_cm_median"]["mean"] == 2.5
    text = markdown(table, {"command": "c", "seeds": [0, 1], "tasks": 2, "skipped": 0, "seconds": 60}, "T")
    assert "| bc | virtual | - | between | no | 2 | 75% ± 25% | 2.50 ± 0.50 |" in text


@pytest.mark.parametrize(
    "options, message",
    [
        (["--algos", "gail"], "learns from demos"),
        (["--algos", "scripted", "--goals", "nowhere"], "goal set"),
        (["--algos", "gail", "--demos", "/no/such/demos"], "no demos at"),
        (["--algos", "ppo", "--set", "n_envs=0"], "n_envs"),
        (["--algos", "ppo", "--timesteps", "10"], "less than one update"),
    ],
)
def test_user_errors_are_one_line_and_exit_2_before_any_task(tmp_path, capsys, options, message):
    assert main(["sweep", *options, "--out", str(tmp_path / "sweep")]) == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1
    assert not (tmp_path / "sweep").exists()
