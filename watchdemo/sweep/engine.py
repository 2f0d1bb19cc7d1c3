"""Run a sweep's tasks as Ray tasks, on this machine or on a cluster, and keep the sweep folder current.

:func:`run_sweep` reads which tasks an earlier sweep into the folder finished (they are skipped),
starts Ray (:func:`connect`), puts each demos set into Ray's object store once, submits every other
task as ``ray.remote(num_cpus=K)(run_task)`` and takes the results as they come: each finished
task's run and record are written (:mod:`watchdemo.sweep.store`), then the table
(:mod:`watchdemo.sweep.table`), so the folder is always up to date. A task that raises is reported
with its error and the others go on; Ctrl-C cancels what is still running and leaves what finished.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import re
import sys
import time
from pathlib import Path
from typing import Any, Iterator, TextIO

from watchdemo.core.errors import UserError
from watchdemo.policies.demos import Demonstrations
from watchdemo.sweep import store
from watchdemo.sweep.grid import Task
from watchdemo.sweep.table import aggregate, write_results
from watchdemo.sweep.task import run_task

#: File stem of the results table inside the sweep folder (``results.json``, ``.md``, ``.png``).
RESULTS = "results"


@dataclasses.dataclass
class Report:
    """How a sweep went: task counts, each failure's error, the wall time and the results table."""

    address: str
    tasks: int
    finished: int
    skipped: int
    errors: list[dict[str, str]]  #: ``{"task": id, "error": one line}`` per failed task
    seconds: float
    table: list[dict[str, Any]]

    def to_json(self) -> dict[str, Any]:
        """The ``--json`` line: engine, address, task counts, seconds, the errors and the table as ``rows``."""
        return {"engine": "ray", "address": self.address, "tasks": self.tasks, "finished": self.finished,
                "failed": len(self.errors), "skipped": self.skipped, "seconds": self.seconds,
                "errors": self.errors, "rows": self.table}


@contextlib.contextmanager
def connect(address: str | None, log: TextIO) -> Iterator[None]:
    """Join the Ray cluster at ``address``, or (None) start Ray on this machine; shut it down after.

    Locally Ray takes every CPU of the machine, runs its workers at normal priority and starts its
    dashboard only where ``ray[default]`` is installed. Workers' output stays in Ray's log files, so the driver prints one line per task.

    Raises:
        UserError: no cluster answers at ``address``.
    """
    import ray

    quiet = {"log_to_driver": False, "logging_level": logging.WARNING}
    if not address:
        # Ray runs its workers at niceness 15, so on a busy machine a sweep would crawl behind every
        # other program; its tasks are the work itself, so they get the priority one run on its own
        # has (as Ray's job manager does for jobs). RAY_worker_niceness set by the user wins.
        os.environ.setdefault("RAY_worker_niceness", "0")
    try:
        context = ray.init(address=address, **quiet) if address else ray.init(address="local", include_dashboard=None, **quiet)
    except ConnectionError as error:
        raise UserError(f"no Ray cluster answers at {address} ({error}): start one with 'ray start --head'") from None
    try:
        cpus = ray.cluster_resources().get("CPU", 0)
        dashboard = f", dashboard http://{context.dashboard_url}" if getattr(context, "dashboard_url", None) else ""
        print(f"ray {ray.__version__} at {address or 'local'}: {cpus:g} CPUs{dashboard}", file=log, flush=True)
        yield
    finally:
        ray.shutdown()


def run_task_in_worker(task: Task, demos: Any) -> dict[str, Any]:
    """:func:`run_task` in a Ray worker, deaf to Ctrl-C.

    A terminal's Ctrl-C goes to the whole process group, and Ray's local workers may be in it: a
    worker it killed would come back as a failed task beside the interrupt. The driver alone
    handles the interrupt: it cancels the tasks under way and keeps what finished.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return run_task(task, demos)


def largest_node_cpus() -> float:
    """The CPUs of the biggest live node of the connected Ray cluster."""
    import ray

    return max((node["Resources"].get("CPU", 0.0) for node in ray.nodes() if node["Alive"]), default=0.0)


def describe(error: Exception) -> str:
    """One line for a task's error: the exception the task raised, else Ray's own (a worker that died)."""
    cause = getattr(error, "cause", None) or error
    text = str(cause).strip().splitlines()
    return f"{type(cause).__name__}: {text[0] if text else ''}"


def plain(text: str) -> str:
    """``text`` without the terminal colour codes Ray puts into remote tracebacks."""
    return re.sub(r"\x1b\[[0-9;]*m", "", text)


def progress_line(record: dict[str, Any], done: int, total: int) -> str:
    """What a finished task printed: its id, time and the success rate and median error of each setting."""
    scores = "; ".join(
        f"{row['goals']}{' perturbed' if row['perturb'] else ''} {row['success_rate']:.0%} placed, "
        f"median {row['placement_error_cm_median']:.2f} cm" for row in record["rows"]
    )
    return f"[{done}/{total}] {record['id']} ({record['seconds']:.0f} s): {scores}"


def run_sweep(
    tasks: list[Task],
    demos: dict[str, Demonstrations],
    out: Path,
    address: str | None = None,
    cpus_per_task: int = 1,
    results: Path | None = None,
    title: str = "Sweep",
    command: str = "watchdemo sweep",
    log: TextIO = sys.stdout,
) -> Report:
    """Run every task not finished in ``out`` before, one Ray task each; write results as they come.

    Args:
        tasks: from :func:`watchdemo.sweep.grid.build_grid`.
        demos: the demos each task's ``demos`` source names, loaded.
        out: the sweep folder (:mod:`watchdemo.sweep.store`).
        address: a Ray cluster (``ray://HOST:10001``, or ``HOST:6379`` from inside its network);
            None: ``RAY_ADDRESS`` where set, else a new Ray instance on this machine.
        cpus_per_task: CPUs Ray reserves for each task (``num_cpus``).
        results: file stem of the table (default ``out/results``).
        title, command: the table's heading and the command it records.

    Raises:
        UserError: no cluster at ``address``; no node has ``cpus_per_task`` CPUs; a task file in
            ``out`` is not that task's.
    """
    import ray
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    address = address or os.environ.get("RAY_ADDRESS")
    records = {task.id: store.finished(out, task) for task in tasks}
    todo = [task for task in tasks if records[task.id] is None]
    skipped = len(tasks) - len(todo)
    errors: list[dict[str, str]] = []
    started = time.perf_counter()

    def rows() -> list[dict[str, Any]]:  # in the grid's order, whatever order the tasks finished in
        return [row for task in tasks if records[task.id] for row in records[task.id]["rows"]]

    def done() -> int:
        return sum(1 for record in records.values() if record)

    def write_table(plot: bool) -> None:
        meta = {"command": command, "engine": "ray", "address": address or "local",
                "seeds": sorted({t.seed for t in tasks}), "tasks": len(tasks), "skipped": skipped,
                "finished": done() - skipped, "failed": len(errors), "seconds": round(time.perf_counter() - started, 1)}
        write_results(results or out / RESULTS, rows(), meta, title, plot)

    if todo:
        with connect(address, log):
            if largest_node_cpus() < cpus_per_task:
                raise UserError(f"--cpus-per-task {cpus_per_task}: no Ray node has that many CPUs "
                                f"(the largest has {largest_node_cpus():g})")
            remote = ray.remote(num_cpus=cpus_per_task)(run_task_in_worker)
            shared = {source: ray.put(demos[source]) for source in {t.demos for t in todo} if source is not None}
            pending = {remote.remote(task, shared.get(task.demos)): task for task in todo}
            print(f"{len(todo)} tasks to run, {skipped} finished before, {cpus_per_task} CPU each; results in {out}",
                  file=log, flush=True)
            with tqdm(total=len(tasks), initial=skipped, desc="sweep", unit="task", file=sys.stderr) as bar:
                try:
                    while pending:
                        (ref,), _ = ray.wait(list(pending), num_returns=1)
                        task = pending.pop(ref)
                        try:
                            result = ray.get(ref)
                        except ray.exceptions.RayError as error:  # the task raised, or its worker died
                            errors.append({"task": task.id, "error": describe(error)})
                            store.save_failure(out, task, describe(error), plain(str(error)))
                            bar.write(f"[failed] {task.id}: {describe(error)}", file=log)
                        else:
                            store.save(out, result)
                            records[task.id] = result["record"]
                            bar.write(progress_line(result["record"], bar.n + 1, len(tasks)), file=log)
                        bar.update()
                        write_table(plot=False)  # the plot once at the end: it costs a CPU second the tasks need
                except KeyboardInterrupt:
                    for ref in pending:
                        ray.cancel(ref, force=True)
                    bar.write(f"interrupted: {done()} of {len(tasks)} tasks have finished, in {out}; "
                              "run the same command again to do the rest", file=log)
                    raise
    write_table(plot=True)
    seconds = round(time.perf_counter() - started, 1)
    return Report(address or "local", len(tasks), done() - skipped, skipped, errors, seconds, aggregate(rows()))
