"""One task of a sweep: train its run, evaluate it in each setting, hand back the result and the run's files.

This is plain Python with no Ray in it: :mod:`watchdemo.sweep.engine` runs it as a Ray task (in a
worker that may be on another machine), and ``experiments/bench_sweep.py`` runs the same function
one task after another. The run is trained in a scratch folder on the worker; its files come back
as bytes so that the machine that started the sweep writes them into the sweep folder, with no
shared file system needed.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from watchdemo.policies.demos import Demonstrations
from watchdemo.policies.evaluate import evaluate
from watchdemo.policies.train import train
from watchdemo.sweep.grid import Task

#: Where a task's run folder goes, inside the sweep folder.
RUNS = "runs"
#: Row fields that time the work rather than measure the policy (they differ between two runs).
TIMING = ("train_seconds",)


def without_timing(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """``rows`` less their :data:`TIMING` fields: what two runs of the same task must agree on exactly."""
    return [{key: value for key, value in row.items() if key not in TIMING} for row in rows]


def run_task(task: Task, demos: Demonstrations | None) -> dict[str, Any]:
    """Train ``task``'s run and evaluate it in every setting.

    Returns:
        ``record``: the task, its training summary and one row per setting (JSON-able; what
        :mod:`watchdemo.sweep.store` writes), and ``files``: the run folder's files, relative
        path -> bytes.
    """
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="watchdemo-sweep-") as scratch:
        run = Path(scratch) / "run"
        trained = train(task.config(), demos, run)
        rows = []
        for goals, perturb in task.settings:
            summary = evaluate(run, goals, perturb=perturb).summary()
            rows.append({
                "variant": task.variant, "demos": task.demos, "timesteps": task.timesteps, "seed": task.seed,
                "train_seconds": trained["seconds"], **summary, "run": f"{RUNS}/{task.id}",
            })
        files = {str(path.relative_to(run)): path.read_bytes() for path in sorted(run.rglob("*")) if path.is_file()}
    record = {"id": task.id, "task": task.to_dict(), "train": trained, "rows": rows,
              "seconds": round(time.perf_counter() - started, 1)}
    return {"record": record, "files": files}
