"""``watchdemo quickstart`` end to end on the virtual watch, with a tiny GAIL budget.

The real thing (default budget, within 15 minutes, its success rates) is measured by running
``watchdemo quickstart --json``; this test checks that every stage runs and the report is complete.
"""

from __future__ import annotations

import json

from watchdemo.cli import main

POLICY_KEYS = {"n_goals", "success_rate", "placement_error_cm_median", "collision_rate", "dtw"}


def test_quickstart_records_builds_trains_evaluates_and_reports(tmp_path, capsys):
    out = tmp_path / "qs"
    assert main(["quickstart", "--out", str(out), "--timesteps", "960", "--json"]) == 0
    captured = capsys.readouterr()
    report = json.loads(captured.out.strip().splitlines()[-1])
    assert set(report) == {"gail", "bc", "seconds", "demos_from"}
    for algo in ("gail", "bc"):
        assert set(report[algo]) == POLICY_KEYS and report[algo]["n_goals"] == 50
        assert (out / "plots" / algo / "paths.png").is_file() and (out / algo / "policy.pt").is_file()
    # The report's figures are those of the saved run: eval of the same run on the same goals agrees.
    assert main(["eval", "--policy", str(out / "gail"), "--goals", "uniform:50", "--json"]) == 0
    again = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert again["success_rate"] == report["gail"]["success_rate"] and again["n_goals"] == 50
    assert (out / "session.mcap").stat().st_size > 100_000  # the six demos really went over UDP
    assert json.loads((out / "report.json").read_text()) == report
    assert "[4/4]" in captured.err


def test_quickstart_refuses_a_folder_that_is_not_empty(tmp_path, capsys):
    (tmp_path / "something").write_text("x")
    assert main(["quickstart", "--out", str(tmp_path)]) == 2
    assert "not empty" in capsys.readouterr().err
