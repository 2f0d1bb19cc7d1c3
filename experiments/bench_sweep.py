"""How much faster a sweep on Ray is than the same tasks run one after another, and that it finds the same.

Six tiny tasks (GAIL, BC and PPO with two seeds each, small budgets, evaluated on ``between`` clean
and perturbed) are run twice in one go: first one after another in this process
(:func:`watchdemo.sweep.task.run_task`, what ``experiments/learning_task.py`` used to do), then as a
local Ray sweep (:func:`watchdemo.sweep.engine.run_sweep`, one task per CPU; its time includes
starting Ray and the workers' imports). The script prints and writes the two wall times, their
ratio and whether every task's rows are identical (timing fields aside) to
``experiments/results/bench_sweep.json``.

    python experiments/bench_sweep.py [--timesteps 2400]
"""

from __future__ import annotations

import argparse
import io
import json
import os
import tempfile
import time
from pathlib import Path

import ray

from watchdemo.policies.demos import load_demonstrations
from watchdemo.sweep.engine import run_sweep
from watchdemo.sweep.grid import build_grid, evaluation_settings, parse_overrides
from watchdemo.sweep.task import run_task, without_timing

RESULTS = Path(__file__).with_name("results")
ALGOS = ["gail", "bc", "ppo"]
SEEDS = [0, 1]
TINY = ["n_envs=2", "n_steps=120", "batch_size=120", "bc_epochs=30", "warm_start_epochs=10"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--timesteps", type=int, default=2400, help="GAIL/PPO budget per task (default 2400)")
    args = parser.parse_args()
    demos = load_demonstrations("scripted")
    tasks = build_grid(ALGOS, SEEDS, {"scripted": demos.digest}, [args.timesteps],
                       evaluation_settings(["between"], "both"), parse_overrides(TINY))

    started = time.perf_counter()
    one_by_one = {task.id: run_task(task, demos if task.demos else None)["record"] for task in tasks}
    sequential = time.perf_counter() - started
    print(f"{len(tasks)} tasks one after another: {sequential:.1f} s", flush=True)

    with tempfile.TemporaryDirectory() as folder:
        started = time.perf_counter()
        report = run_sweep(tasks, {"scripted": demos}, Path(folder), log=io.StringIO())
        swept = time.perf_counter() - started
        saved = {task.id: json.loads((Path(folder) / "tasks" / f"{task.id}.json").read_text()) for task in tasks}
    print(f"the same {len(tasks)} tasks as a Ray sweep: {swept:.1f} s", flush=True)
    identical = all(without_timing(saved[i]["rows"]) == without_timing(one_by_one[i]["rows"]) for i in one_by_one)
    result = {
        "tasks": [task.id for task in tasks],
        "settings": TINY + [f"timesteps={args.timesteps}"],
        "cpus": os.cpu_count(),
        "ray": ray.__version__,
        "load_average_at_end": os.getloadavg()[0],
        "sequential_seconds": round(sequential, 1),
        "sweep_seconds": round(swept, 1),
        "ratio": round(swept / sequential, 3),
        "failed": len(report.errors),
        "identical_rows": identical,
        "task_seconds_one_by_one": {i: r["seconds"] for i, r in one_by_one.items()},
    }
    print(f"ratio {result['ratio']:.2f} (target <= 0.6); rows identical per task: {identical}")
    (RESULTS / "bench_sweep.json").write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
