"""The paper's learning task (section V.B), over several seeds: GAIL with and without each aid, and baselines.

Every variant (:data:`watchdemo.sweep.grid.VARIANTS`) is trained on the same six demonstrations
(default: the virtual human's true wrist paths, ``--demos virtual``; give a ``watchdemo demos build``
folder to use the watch pipeline's), then evaluated on ``between`` (the paper's green goals) and
``uniform:50`` (50 unseen goals), each clean and perturbed (action noise 0.1, start jitter 5 cm).
The table gives the mean and the standard deviation over seeds of success rate, median placement
error, collision rate and DTW distance to the virtual human's paths.

This is ``watchdemo sweep`` with the paper's settings: each variant x seed is one Ray task, on all
of this machine's cores, or on a cluster with ``--address``.

    python experiments/learning_task.py --quick          # smaller budget, 3 seeds
    python experiments/learning_task.py --seeds 0 1 2 3 4
    python experiments/learning_task.py --address ray://HEAD:10001

Tasks go to ``experiments/results/tmp/learning_task[_quick]/`` (git-ignored; one JSON per finished
task and its run folder) and finished ones are skipped, so an interrupted benchmark picks up where it
stopped. Results: ``learning_task.json``, ``.md`` and ``.png`` in ``experiments/results/``
(``_quick`` suffixed with ``--quick``, ``_TAG`` with ``--tag``), rewritten after every task.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from watchdemo.policies.config import TrainConfig
from watchdemo.policies.demos import load_demonstrations
from watchdemo.sweep.engine import run_sweep
from watchdemo.sweep.grid import VARIANTS, build_grid, evaluation_settings

RESULTS = Path(__file__).with_name("results")
TITLE = "Learning task: placing the cube on unseen shelf goals"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="smaller GAIL/PPO budget (60k steps) for a fast look")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds (default 0 1 2)")
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS), help="which variants")
    parser.add_argument("--demos", default="virtual", help="demos folder or built-in set (default virtual)")
    parser.add_argument("--timesteps", type=int, help="GAIL/PPO budget (default 600000, or 60000 with --quick)")
    parser.add_argument("--tag", help="write the results to learning_task[_quick]_TAG.{json,md,png} (for ablations on fewer seeds)")
    parser.add_argument("--address", help="Ray cluster to run on (default: RAY_ADDRESS, else this machine)")
    parser.add_argument("--cpus-per-task", type=int, default=1, help="CPUs Ray reserves per task (default 1)")
    args = parser.parse_args()
    timesteps = args.timesteps or (60_000 if args.quick else TrainConfig().timesteps)
    suffix = ("_quick" if args.quick else "") + (f"_{args.tag}" if args.tag else "")
    command = "python experiments/learning_task.py " + " ".join(
        (["--quick"] if args.quick else []) + ["--seeds", *map(str, args.seeds)] + ["--demos", args.demos]
        + (["--timesteps", str(args.timesteps)] if args.timesteps else [])
        + (["--variants", *args.variants] if args.variants != list(VARIANTS) else [])
        + (["--tag", args.tag] if args.tag else [])
    )
    demos = load_demonstrations(args.demos)
    settings = evaluation_settings(["between", "uniform:50"], "both")
    tasks = build_grid(args.variants, args.seeds, {args.demos: demos.digest}, [timesteps], settings)
    report = run_sweep(
        tasks, {args.demos: demos}, RESULTS / "tmp" / f"learning_task{'_quick' if args.quick else ''}",
        address=args.address, cpus_per_task=args.cpus_per_task, results=RESULTS / f"learning_task{suffix}",
        title=TITLE, command=command,
    )
    print(f"{report.finished} tasks trained, {report.skipped} done before, {len(report.errors)} failed: "
          f"{RESULTS / f'learning_task{suffix}.md'}")
    print((RESULTS / f"learning_task{suffix}.md").read_text())


if __name__ == "__main__":
    main()
