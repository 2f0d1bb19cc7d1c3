"""``watchdemo sweep``: a grid of training runs and their evaluation, each a Ray task.

Nothing heavy is imported here: Ray, torch and MuJoCo load inside the handler.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from watchdemo.core.cli_options import positive_int


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``sweep`` to ``subparsers``."""
    from watchdemo.sweep.grid import VARIANTS

    parser = subparsers.add_parser(
        "sweep",
        help="train and evaluate a grid of learners x seeds x demos x budgets, each a Ray task, into one table",
        description=(
            "Train every learner (gail, bc, ppo, scripted, or an ablation variant) with every seed, demos set "
            "and budget, and evaluate each run in every setting; each training+evaluation is one Ray task. "
            "Locally by default (Ray on this machine, all its CPUs); --address or RAY_ADDRESS runs it on a "
            "cluster. DIR gets, as each task finishes, tasks/ID.json (its rows, written atomically), runs/ID/ "
            "(the run folder, for 'watchdemo eval --policy'), then results.json, results.md and results.png "
            "(mean and std over seeds). Running the same command again skips finished tasks and retries "
            "failed ones; Ctrl-C leaves finished results intact. Exit status 1 when a task failed."
        ),
    )
    parser.add_argument("--demos", nargs="+", metavar="D", help="demos folders from 'watchdemo demos build' or "
                        "built-in sets (scripted, virtual); needed by gail and bc")
    parser.add_argument("--algos", nargs="+", required=True, choices=list(VARIANTS), metavar="ALGO",
                        help=f"learners and variants: {', '.join(VARIANTS)}")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0], metavar="S", help="training seeds (default 0)")
    parser.add_argument("--timesteps", nargs="+", type=positive_int, metavar="N",
                        help="GAIL/PPO budgets, env steps (default 600000)")
    parser.add_argument("--goals", nargs="+", default=["between", "uniform:50"], metavar="SET",
                        help="evaluation goal sets: demo, between, uniform:N (default between uniform:50)")
    parser.add_argument("--perturb", choices=("both", "yes", "no"), default="both",
                        help="evaluate clean, perturbed or both (default both)")
    parser.add_argument("--set", nargs="+", default=[], metavar="FIELD=VALUE", dest="overrides",
                        help="TrainConfig settings for every task, e.g. n_envs=2 bc_epochs=20")
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="sweep folder (re-use it to resume)")
    parser.add_argument("--address", help="Ray cluster to run on: ray://HEAD:10001 (default: RAY_ADDRESS, else "
                        "Ray on this machine)")
    parser.add_argument("--cpus-per-task", type=positive_int, default=1, metavar="K",
                        help="CPUs reserved for each task (default 1: training uses one thread)")
    parser.add_argument("--json", action="store_true", help="print the report as one JSON line, last")
    parser.set_defaults(func=_sweep)


def _sweep(args: argparse.Namespace) -> int:
    from watchdemo.policies.config import TrainConfig
    from watchdemo.policies.demos import load_demonstrations
    from watchdemo.sweep.engine import RESULTS, run_sweep
    from watchdemo.sweep.grid import USES_DEMOS, algo_of, build_grid, evaluation_settings, parse_overrides

    settings = evaluation_settings(args.goals, args.perturb)
    overrides = parse_overrides(args.overrides)
    learns_from_demos = any(algo_of(name) in USES_DEMOS for name in args.algos)
    sources = dict.fromkeys(args.demos or []) if learns_from_demos else {}
    demos = {source: load_demonstrations(source) for source in sources}
    tasks = build_grid(args.algos, args.seeds, {s: d.digest for s, d in demos.items()},
                       args.timesteps or [TrainConfig().timesteps], settings, overrides)
    command = "watchdemo " + shlex.join(sys.argv[1:]) if sys.argv[1:2] == ["sweep"] else "watchdemo sweep"
    report = run_sweep(tasks, demos, args.out, address=args.address, cpus_per_task=args.cpus_per_task,
                       command=command)
    print(f"{report.finished} tasks finished, {report.skipped} skipped (done before), {len(report.errors)} failed "
          f"in {report.seconds:.0f} s: {args.out / f'{RESULTS}.md'}")
    if args.json:
        print(json.dumps(report.to_json()))
    return 1 if report.errors else 0
