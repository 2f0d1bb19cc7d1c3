"""Real local Ray sweeps of tiny tasks, run as ``watchdemo sweep`` in a subprocess.

A sweep of two tasks (the scripted expert, and BC for a few epochs) is stopped after its first
task finished, by Ctrl-C (SIGINT to the process group, as a terminal sends it) or SIGKILL; run
again, it skips that task, trains the other, and writes the same table as the two tasks run one
after another in this process, row for row. A task that fails is reported with its error while
the rest finish, and a re-run tries it again.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from watchdemo.policies.demos import load_demonstrations
from watchdemo.sweep import store
from watchdemo.sweep.grid import build_grid, evaluation_settings, parse_overrides
from watchdemo.sweep.table import aggregate
from watchdemo.sweep.task import run_task, without_timing

#: BC's epochs (some seconds of training) keep it running well after the scripted task has finished.
TINY = ["n_envs=2", "n_steps=40", "batch_size=40", "bc_epochs=300"]
SWEEP = [sys.executable, "-m", "watchdemo.cli", "sweep", "--goals", "between", "--perturb", "no", "--json"]
TWO_TASKS = [*SWEEP, "--demos", "scripted", "--algos", "scripted", "bc", "--set", *TINY]


def report_of(result: subprocess.CompletedProcess) -> dict:
    """The ``--json`` line, which comes last."""
    return json.loads(result.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def one_after_another() -> dict[str, dict]:
    """The two tasks' records, run in this process one after the other, without Ray."""
    demos = load_demonstrations("scripted")
    tasks = build_grid(["scripted", "bc"], [0], {"scripted": demos.digest}, [400_000],
                       evaluation_settings(["between"], "no"), parse_overrides(TINY))
    return {task.id: run_task(task, demos if task.demos else None)["record"] for task in tasks}


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "sigkill"])
def test_a_sweep_stopped_after_its_first_task_resumes_to_the_same_table(tmp_path, one_after_another, stop):
    out = tmp_path / "sweep"
    scripted, bc = one_after_another
    # The record itself, not any *.json: the atomic writer's hidden ``.ID.partial.json`` comes first.
    record = out / store.TASKS / f"{scripted}.json"
    # As from a terminal: a test run in the background (nohup, CI) would pass on SIGINT ignored.
    process = subprocess.Popen([*TWO_TASKS, "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, start_new_session=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 300
        while not record.exists() and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert process.poll() is None, "the sweep ended before it could be stopped: " + process.stderr.read()[-2000:]
        os.killpg(process.pid, stop)
        stdout, _ = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == (130 if stop == signal.SIGINT else -signal.SIGKILL)
    assert sorted(p.stem for p in (out / store.TASKS).iterdir()) == [scripted]  # BC was still training
    if stop == signal.SIGINT:
        assert f"interrupted: 1 of 2 tasks have finished, in {out}" in stdout
        # A Ctrl-C that lands while the tables are written leaves no half-written one (under load it
        # once left results.md.tmp, from a writer of the table's own).
        assert not list(out.glob(".results.partial.*"))

    resumed = subprocess.run([*TWO_TASKS, "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert not list(out.glob(".results.partial.*"))  # what a SIGKILL left half-written is replaced whole
    report = report_of(resumed)
    assert {k: report[k] for k in ("engine", "address", "tasks", "finished", "failed", "skipped")} == {
        "engine": "ray", "address": "local", "tasks": 2, "finished": 1, "failed": 0, "skipped": 1}
    expected = [row for record in one_after_another.values() for row in record["rows"]]
    assert report["rows"] == json.loads(json.dumps(aggregate(expected)))
    for task_id, record in one_after_another.items():  # each task's own rows, identical to the in-process run
        saved = json.loads((out / store.TASKS / f"{task_id}.json").read_text())
        assert without_timing(saved["rows"]) == without_timing(record["rows"])
    assert json.loads((out / "results.json").read_text())["table"] == report["rows"]
    assert "| bc | scripted | - | between | no | 1 |" in (out / "results.md").read_text()
    assert (out / "results.png").stat().st_size > 0
    assert (out / "runs" / bc / "policy.pt").is_file()


def test_a_failing_task_is_reported_the_rest_finish_and_a_rerun_tries_it_again(tmp_path):
    # A learning rate of a million makes PPO diverge: NaN actions, and torch refuses to sample them.
    command = [*SWEEP, "--algos", "ppo", "scripted", "--timesteps", "240", "--set", *TINY, "learning_rate=1e6",
               "--out", str(tmp_path / "sweep")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert result.returncode == 1, result.stderr[-2000:]
    report = report_of(result)
    assert (report["tasks"], report["finished"], report["failed"]) == (2, 1, 1)
    (error,) = report["errors"]
    assert error["task"].startswith("ppo-240-seed0-") and error["error"].startswith("ValueError: Expected parameter")
    assert f"[failed] {error['task']}: ValueError" in result.stdout
    failure = json.loads((tmp_path / "sweep" / store.FAILED / f"{error['task']}.json").read_text())
    assert 'watchdemo/policies/train.py", line' in failure["traceback"] and "\x1b[" not in failure["traceback"]
    assert [e["variant"] for e in report["rows"]] == ["scripted"]

    again = report_of(subprocess.run(command, capture_output=True, text=True, timeout=600))
    assert (again["skipped"], again["finished"], again["failed"]) == (1, 0, 1)


def test_more_cpus_per_task_than_any_node_has_is_a_user_error(tmp_path):
    command = [*SWEEP, "--algos", "scripted", "--cpus-per-task", "999", "--out", str(tmp_path / "sweep")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 2
    assert "watchdemo sweep: error: --cpus-per-task 999: no Ray node has that many CPUs" in result.stderr
