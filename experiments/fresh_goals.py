"""Do the learning task's figures hold on goal draws nobody tuned on?

    .venv/bin/python experiments/fresh_goals.py RUN [RUN ...] [--goals 200] [--goal-seeds 101 202 303]

Each run (say the learning task's three GAIL seeds on the quickstart's demos) is evaluated on
``uniform:N`` drawn with goal seeds that no setting, threshold or figure in this project was tuned
on (the learning task, the quickstart and every README figure use the default draw, seed 0),
clean and perturbed. Prints the mean and spread over runs and writes
``experiments/results/fresh_goals.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from watchdemo.policies.evaluate import evaluate

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--goals", type=int, default=200)
    parser.add_argument("--goal-seeds", type=int, nargs="+", default=[101, 202, 303])
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "fresh_goals.json")
    args = parser.parse_args()
    rows = []
    for run, goal_seed in zip(args.runs, args.goal_seeds):
        for perturb in (False, True):
            summary = evaluate(run, f"uniform:{args.goals}", perturb=perturb, goal_seed=goal_seed).summary()
            rows.append({"run": str(run), "goal_seed": goal_seed, "perturb": perturb, **summary})
            print(f"{run} goal seed {goal_seed} {'perturbed' if perturb else 'clean':9s} success {summary['success_rate']:.1%} "
                  f"median {summary['placement_error_cm_median']:.2f} cm collisions {summary['collision_rate']:.1%}")
    table = {}
    for perturb in (False, True):
        group = [r for r in rows if r["perturb"] == perturb]
        table["perturbed" if perturb else "clean"] = {
            key: {"mean": float(np.mean([r[key] for r in group])), "std": float(np.std([r[key] for r in group]))}
            for key in ("success_rate", "placement_error_cm_median", "collision_rate")
        }
    for name, entry in table.items():
        print(f"{name:9s} success {entry['success_rate']['mean']:.1%} ± {entry['success_rate']['std']:.1%}, median "
              f"{entry['placement_error_cm_median']['mean']:.2f} cm, collisions {entry['collision_rate']['mean']:.1%}")
    command = "experiments/fresh_goals.py " + " ".join(map(str, args.runs)) + f" --goals {args.goals} --goal-seeds " + " ".join(map(str, args.goal_seeds))
    args.out.write_text(json.dumps({"command": command, "table": table, "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
