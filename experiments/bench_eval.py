"""Benchmark of ``watchdemo eval``: 200 goals evaluated and written (CSV, MCAP, summary) per learner.

Target: ``eval`` of 200 goals in under a minute on this machine (2 cores), for a network policy
(BC: the same SB3 policy and normaliser that GAIL runs load), the ProMP and the scripted expert.
Each run is evaluated as the command line does it: every episode, both DTW measures (the virtual
demos as the reference), the region and hull figures, then the files of ``--out``.

Run:  .venv/bin/python experiments/bench_eval.py [--goals uniform:200]
Writes experiments/results/bench_eval.json and prints the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from watchdemo.policies.config import TrainConfig
from watchdemo.policies.demos import load_demonstrations
from watchdemo.policies.evaluate import evaluate
from watchdemo.policies.rollouts import write_rollouts
from watchdemo.policies.train import train

RESULTS = Path(__file__).with_name("results") / "bench_eval.json"
TARGET_SECONDS = 60.0
#: Learners timed: (name, settings). BC trains briefly: its speed, not its skill, is measured.
LEARNERS = (("bc", {"algo": "bc", "bc_epochs": 5, "relabel": "none"}), ("promp", {"algo": "promp"}),
            ("scripted", {"algo": "scripted"}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--goals", default="uniform:200", help="goal set (default uniform:200)")
    args = parser.parse_args()
    demos = load_demonstrations("virtual")
    results = {}
    with tempfile.TemporaryDirectory() as folder:
        for name, settings in LEARNERS:
            run = Path(folder) / name
            train(TrainConfig(**settings), demos if settings["algo"] != "scripted" else None, run)
            started = time.perf_counter()
            evaluation = evaluate(run, args.goals, demos=demos)
            evaluated = time.perf_counter() - started
            write_rollouts(evaluation, Path(folder) / f"{name}-out")
            total = time.perf_counter() - started
            summary = evaluation.summary()
            results[name] = {"evaluate_seconds": round(evaluated, 1), "with_files_seconds": round(total, 1),
                             "n_goals": summary["n_goals"], "success_rate": summary["success_rate"]}
            print(f"{name}: {summary['n_goals']} goals evaluated in {evaluated:.1f} s, "
                  f"{total:.1f} s with the files written", flush=True)
    report = {
        "goals": args.goals,
        "learners": results,
        "load_average_1min": os.getloadavg()[0],
        "cpu_count": os.cpu_count(),
        "target_met": {f"with_files_seconds<{TARGET_SECONDS:.0f}": all(
            r["with_files_seconds"] < TARGET_SECONDS for r in results.values())},
    }
    RESULTS.write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report["target_met"]))


if __name__ == "__main__":
    main()
