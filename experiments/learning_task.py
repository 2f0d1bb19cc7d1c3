"""The paper's learning task (section V.B), over several seeds: GAIL with and without each aid, and baselines.

Every variant is trained on the same six demonstrations (default: the virtual human's true wrist
paths, ``--demos virtual``; give a ``watchdemo demos build`` folder to use the watch pipeline's),
then evaluated on ``between`` (the paper's green goals) and ``uniform:50`` (50 unseen goals), each
clean and perturbed (action noise 0.1, start jitter 5 cm). The table gives the mean and the
standard deviation over seeds of success rate, median placement error, collision rate and DTW
distance to the virtual human's paths and to the demos (the nearest demo moved onto the same start
and goal). ``promp`` (a ProMP of the demos' paths) and ``scripted`` train nothing random and run once.

    python experiments/learning_task.py --quick          # smaller budget, 3 seeds
    python experiments/learning_task.py --seeds 0 1 2 3 4
    python experiments/learning_task.py --variants promp --tag promp --beside experiments/results/learning_task.json

``--beside FILE.json`` puts the table of an earlier run of this script (GAIL's, say) into the
Markdown next to the new rows, so a new learner is compared without retraining the old ones.

Runs go to ``experiments/results/tmp/learning_task/DIGEST/`` (git-ignored; DIGEST names the demos) and are reused when present (delete them to
retrain), so an interrupted benchmark picks up where it stopped. Results: ``learning_task.json`` and
``learning_task.md`` in ``experiments/results/`` (``_quick`` suffixed with ``--quick``), rewritten
after every run.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from watchdemo.policies.config import TrainConfig
from watchdemo.policies.demos import load_demonstrations
from watchdemo.policies.evaluate import evaluate
from watchdemo.policies.runs import SUMMARY
from watchdemo.policies.train import train

RESULTS = Path(__file__).with_name("results")

#: Variant name -> TrainConfig settings. "gail" is the default configuration; the "gail-no-*"
#: variants switch one aid off, "gail+*" switch an extra one on.
VARIANTS = {
    "gail": {},
    "gail-no-task-term": {"task_weight": 0.0},
    "gail-task-xy": {"task_axes": "xy"},
    "gail-no-relabel": {"relabel": "none"},
    "gail-plain": {
        "task_weight": 0.0, "relabel": "none", "normalize": False, "warm_start_epochs": 0,
        "task_clearance": 0.0, "collision_penalty": 0.0, "success_bonus": 0.0,
    },
    "gail+hindsight": {"relabel": "hindsight+shift"},
    "gail-no-normalize": {"normalize": False},
    "gail-no-warm-start": {"warm_start_epochs": 0},
    "gail-no-carry": {"task_clearance": 0.0},
    "gail-no-outcome": {"collision_penalty": 0.0, "success_bonus": 0.0},
    "gail-previous-defaults": {"task_clearance": 0.0, "collision_penalty": 0.0, "success_bonus": 0.0},
    "gail+lift": {"demo_lift": 0.008},
    "bc": {"algo": "bc"},
    "bc-no-relabel": {"algo": "bc", "relabel": "none"},
    "ppo-task-term": {"algo": "ppo"},
    "promp": {"algo": "promp"},
    "scripted": {"algo": "scripted"},
}
#: Variants that train nothing random (the same run whatever the seed): run with the first seed only.
DETERMINISTIC = ("promp", "scripted")
#: Evaluation settings: (goal set, perturbed).
SETTINGS = (("between", False), ("between", True), ("uniform:50", False), ("uniform:50", True))
#: Figures aggregated over seeds.
FIGURES = ("success_rate", "placement_error_cm_median", "collision_rate", "dtw", "dtw_demos")


def run_one(variant: str, seed: int, timesteps: int, demos, runs: Path) -> list[dict]:
    """Train (unless already trained) and evaluate one variant with one seed in every setting."""
    settings = {"timesteps": timesteps, **VARIANTS[variant], "seed": seed}
    # Runs are reused only for the same demos: the folder is named after their digest.
    run = runs / demos.digest[:12] / (f"{variant}-seed{seed}" + (f"-{timesteps}" if timesteps != 200_000 else ""))
    if not (run / SUMMARY).is_file():  # written last: the run is complete
        train(TrainConfig(**settings), demos, run)
    trained = json.loads((run / SUMMARY).read_text())
    rows = []
    for goals, perturb in SETTINGS:
        summary = evaluate(run, goals, perturb=perturb).summary()
        rows.append({"variant": variant, "seed": seed, "train_seconds": trained.get("seconds"), **summary})
    return rows


def aggregate(rows: list[dict]) -> list[dict]:
    """Mean and standard deviation over seeds of each figure, per variant and setting."""
    table = []
    for variant in dict.fromkeys(r["variant"] for r in rows):
        for goals, perturb in SETTINGS:
            group = [r for r in rows if r["variant"] == variant and r["goals"] == goals and r["perturb"] == perturb]
            if not group:
                continue
            entry = {"variant": variant, "goals": goals, "perturb": perturb, "seeds": len(group)}
            for figure in FIGURES:
                values = np.array([r.get(figure) for r in group], dtype=float)  # None (not measured) is NaN
                entry[figure] = {"mean": float(values.mean()), "std": float(values.std())}
            table.append(entry)
    return table


def _cell(figure: dict | None, percent: bool, digits: int = 1) -> str:
    """``mean ± std`` of an aggregated figure; a dash where it was not measured."""
    if figure is None or np.isnan(figure["mean"]):
        return "—"
    if percent:
        return f"{figure['mean']:.0%} ± {figure['std']:.0%}"
    return f"{figure['mean']:.{digits}f} ± {figure['std']:.{digits}f}"


def markdown(table: list[dict], meta: dict, beside: list[dict] | None = None) -> str:
    """The aggregated table as Markdown, one line per variant and setting (``beside``'s rows after, marked)."""
    lines = [
        "# Learning task: placing the cube on unseen shelf goals",
        "",
        f"Command: `{meta['command']}`. Demos: {meta['demos']} (6). GAIL/PPO budget: {meta['timesteps']} steps. "
        f"Seeds: {meta['seeds']}. Mean ± std over seeds. Wall time: {meta['seconds'] / 60:.0f} min."
        + (f" Rows marked * are from {meta['beside']}, not rerun." if beside else ""),
        "",
        "| variant | goals | perturbed | seeds | success | median error (cm) | collisions | DTW to human (cm) | DTW to demos (cm) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for e in [*table, *({**row, "variant": f"{row['variant']}*"} for row in beside or [])]:
        cells = [
            _cell(e["success_rate"], True),
            _cell(e["placement_error_cm_median"], False, 2),
            _cell(e["collision_rate"], True),
            _cell(e["dtw"], False),
            _cell(e.get("dtw_demos"), False),
        ]
        lines.append(f"| {e['variant']} | {e['goals']} | {'yes' if e['perturb'] else 'no'} | {e['seeds']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def vec_env_benchmark(demos, timesteps: int) -> dict:
    """GAIL training speed (env steps/s) with all envs in-process vs one process per env."""
    import tempfile

    speeds = {}
    for vec_env in ("dummy", "subproc"):
        with tempfile.TemporaryDirectory() as folder:
            summary = train(TrainConfig(timesteps=timesteps, vec_env=vec_env), demos, Path(folder) / "run")
        speeds[vec_env] = summary["steps_per_second"]
        print(f"{vec_env}: {speeds[vec_env]:.0f} steps/s", flush=True)
    (RESULTS / "learning_task_vec_env.json").write_text(json.dumps({"timesteps": timesteps, "steps_per_second": speeds}, indent=1))
    return speeds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="smaller GAIL/PPO budget (60k steps) for a fast look")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds (default 0 1 2)")
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS), help="which variants")
    parser.add_argument("--demos", default="virtual", help="demos folder or built-in set (default virtual)")
    parser.add_argument("--timesteps", type=int, help="GAIL/PPO budget (default 400000, or 60000 with --quick)")
    parser.add_argument("--tag", help="write the results to learning_task[_quick]_TAG.{json,md} (for ablations on fewer seeds)")
    parser.add_argument("--vec-bench", action="store_true", help="only measure GAIL steps/s with dummy vs subproc envs")
    parser.add_argument("--beside", type=Path, help="an earlier results JSON of this script whose table is shown "
                        "beside the new rows in the Markdown (not rerun)")
    args = parser.parse_args()
    if args.vec_bench:
        vec_env_benchmark(load_demonstrations(args.demos), args.timesteps or 19_200)
        return
    timesteps = args.timesteps or (60_000 if args.quick else TrainConfig().timesteps)
    runs = RESULTS / "tmp" / f"learning_task{'_quick' if args.quick else ''}"
    suffix = ("_quick" if args.quick else "") + (f"_{args.tag}" if args.tag else "")
    demos = load_demonstrations(args.demos)
    started = time.perf_counter()
    rows: list[dict] = []
    meta = {
        "command": "python experiments/learning_task.py " + " ".join(
            (["--quick"] if args.quick else []) + ["--seeds", *map(str, args.seeds)] + ["--demos", args.demos]
            + (["--timesteps", str(args.timesteps)] if args.timesteps else [])
            + (["--variants", *args.variants] if args.variants != list(VARIANTS) else [])
            + (["--tag", args.tag] if args.tag else [])
            + (["--beside", str(args.beside)] if args.beside else [])
        ),
        "demos": args.demos,
        "timesteps": timesteps,
        "seeds": args.seeds,
        **({"beside": str(args.beside)} if args.beside else {}),
    }
    beside = json.loads(args.beside.read_text())["table"] if args.beside else None
    for variant in args.variants:
        for seed in args.seeds if variant not in DETERMINISTIC else args.seeds[:1]:
            rows += run_one(variant, seed, timesteps, demos, runs)
            table = aggregate(rows)
            meta["seconds"] = time.perf_counter() - started
            (RESULTS / f"learning_task{suffix}.json").write_text(json.dumps({"meta": meta, "table": table, "runs": rows}, indent=1))
            (RESULTS / f"learning_task{suffix}.md").write_text(markdown(table, meta, beside))
            uniform = [r for r in rows[-4:] if r["goals"] == "uniform:50"]
            print(
                f"{variant} seed {seed}: uniform:50 success {uniform[0]['success_rate']:.0%} "
                f"(perturbed {uniform[1]['success_rate']:.0%}), median error {uniform[0]['placement_error_cm_median']:.2f} cm, "
                f"collisions {uniform[0]['collision_rate']:.0%}",
                flush=True,
            )
    print(markdown(aggregate(rows), meta, beside))


if __name__ == "__main__":
    main()
