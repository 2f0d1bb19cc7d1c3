"""How much faster a sweep on Ray is than the same tasks run one after another, and that it finds the same.

Six tiny tasks (GAIL, BC and PPO with two seeds each, small budgets, evaluated on ``between`` clean
and perturbed) are run twice in one go, each time as a fresh command timed from start to end:
first one after another in one process (this script with ``--one-by-one``, as
``experiments/learning_task.py`` used to run them), then as ``watchdemo sweep`` on a local Ray
instance (one task per CPU; its time includes starting Ray and the workers' imports). The script
prints and writes the two wall times, their ratio and whether every task's rows are identical
(timing fields aside) to ``experiments/results/bench_sweep.json``, with what the machine had to
give: the load average, and how much faster two processes get a fixed loop done than one, before
and after (2.0 on two free cores; the machine is shared, so often less).

    python experiments/bench_sweep.py [--timesteps 9600]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RESULTS = Path(__file__).with_name("results")
ALGOS = ["gail", "bc", "ppo"]
SEEDS = ["0", "1"]
TINY = ["n_envs=2", "n_steps=120", "batch_size=120", "bc_epochs=100", "warm_start_epochs=10"]
GOALS = ["--goals", "between", "--perturb", "both"]


def one_by_one(out: Path, timesteps: int) -> None:
    """Run the sweep's tasks one after another in this process; write each record to ``out/ID.json``."""
    from watchdemo.core.files import atomic_write_json
    from watchdemo.policies.demos import load_demonstrations
    from watchdemo.sweep.grid import build_grid, evaluation_settings, parse_overrides
    from watchdemo.sweep.task import run_task

    demos = load_demonstrations("scripted")
    tasks = build_grid(ALGOS, [int(s) for s in SEEDS], {"scripted": demos.digest}, [timesteps],
                       evaluation_settings(["between"], "both"), parse_overrides(TINY))
    for task in tasks:
        atomic_write_json(out / f"{task.id}.json", run_task(task, demos if task.demos else None)["record"])


def spin(count: int = 5_000_000) -> float:
    """Seconds of a fixed pure-Python loop."""
    started = time.perf_counter()
    total = 0
    for i in range(count):
        total += i * i
    return time.perf_counter() - started


def two_process_speedup() -> float:
    """How much more work two processes get done than one right now (2.0 on two idle cores)."""
    from multiprocessing import Pool

    alone = spin()
    with Pool(2) as pool:
        together = max(pool.map(spin, [5_000_000] * 2))
    return 2 * alone / together


def timed(command: list[str]) -> float:
    """Run ``command`` (its output thrown away); return its wall time in seconds."""
    started = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--timesteps", type=int, default=9600, help="GAIL/PPO budget per task (default 9600)")
    parser.add_argument("--one-by-one", type=Path, metavar="DIR", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one_by_one:
        one_by_one(args.one_by_one, args.timesteps)
        return
    from watchdemo.sweep.task import without_timing

    load_before, capacity_before = os.getloadavg()[0], two_process_speedup()
    with tempfile.TemporaryDirectory() as folder:
        sequential_out, sweep_out = Path(folder) / "one_by_one", Path(folder) / "sweep"
        sequential_out.mkdir()
        sequential = timed([sys.executable, __file__, "--one-by-one", str(sequential_out), "--timesteps", str(args.timesteps)])
        print(f"6 tasks one after another: {sequential:.1f} s", flush=True)
        swept = timed([sys.executable, "-m", "watchdemo.cli", "sweep", "--demos", "scripted", "--algos", *ALGOS,
                       "--seeds", *SEEDS, "--timesteps", str(args.timesteps), "--set", *TINY, *GOALS,
                       "--out", str(sweep_out)])
        print(f"the same tasks as a Ray sweep: {swept:.1f} s", flush=True)
        alone = {p.name: json.loads(p.read_text()) for p in sorted(sequential_out.glob("*.json"))}
        swept_records = {p.name: json.loads(p.read_text()) for p in sorted((sweep_out / "tasks").glob("*.json"))}
    identical = alone.keys() == swept_records.keys() and all(
        without_timing(alone[name]["rows"]) == without_timing(swept_records[name]["rows"]) for name in alone)
    import ray

    result = {
        "tasks": sorted(name.removesuffix(".json") for name in alone),
        "settings": TINY + [f"timesteps={args.timesteps}"] + GOALS,
        "cpus": os.cpu_count(),
        "ray": ray.__version__,
        "load_average_before": round(load_before, 2),
        "load_average_after": round(os.getloadavg()[0], 2),
        "two_process_speedup_before_after": [round(capacity_before, 2), round(two_process_speedup(), 2)],
        "sequential_seconds": round(sequential, 1),
        "sweep_seconds": round(swept, 1),
        "ratio": round(swept / sequential, 3),
        "identical_rows": identical,
        "task_seconds_one_by_one": {name.removesuffix(".json"): r["seconds"] for name, r in alone.items()},
        "task_seconds_in_sweep": {name.removesuffix(".json"): r["seconds"] for name, r in swept_records.items()},
    }
    print(f"ratio {result['ratio']:.2f} (target <= 0.6); every task's rows identical: {identical}")
    (RESULTS / "bench_sweep.json").write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
