"""A sweep folder: one JSON file per finished task, the runs' files, and the tasks that failed.

``DIR/tasks/ID.json`` is written last and atomically (write, then rename), so it exists only for a
task whose run and rows are complete: a re-run skips exactly those tasks, whatever stopped the
sweep before (Ctrl-C, a crash, a SIGKILL). ``DIR/runs/ID/`` is the task's run folder (what
``watchdemo eval --policy`` reads); ``DIR/failed/ID.json`` holds a failed task's error and
traceback until a re-run succeeds. Everything is JSON or the run's own tensor files; nothing is
pickled.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from watchdemo.core.errors import UserError
from watchdemo.core.files import atomic_write_json
from watchdemo.policies.runs import read_json
from watchdemo.sweep.grid import Task
from watchdemo.sweep.task import RUNS

TASKS = "tasks"
FAILED = "failed"


def finished(out: Path, task: Task) -> dict[str, Any] | None:
    """The record of ``task`` if an earlier sweep into ``out`` finished it, else None.

    Raises:
        UserError: the task's file is unreadable or holds another task (edited by hand).
    """
    path = out / TASKS / f"{task.id}.json"
    if not path.is_file():
        return None
    record = read_json(path)
    if record.get("task") != task.to_dict() or not isinstance(record.get("rows"), list):
        raise UserError(f"{path} is not the result of task {task.id}: delete it to run the task again")
    return record


def save(out: Path, result: dict[str, Any]) -> None:
    """Write a task's run folder, then its record (the mark that it finished); clear an earlier failure."""
    record = result["record"]
    run = out / RUNS / record["id"]
    partial = run.with_name(run.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    for name, data in result["files"].items():
        (partial / name).parent.mkdir(parents=True, exist_ok=True)
        (partial / name).write_bytes(data)
    shutil.rmtree(run, ignore_errors=True)  # left by a sweep stopped between the rename and the record
    partial.rename(run)
    (out / TASKS).mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / TASKS / f"{record['id']}.json", record)
    (out / FAILED / f"{record['id']}.json").unlink(missing_ok=True)


def save_failure(out: Path, task: Task, error: str, traceback: str) -> None:
    """Write why ``task`` failed to ``DIR/failed/ID.json`` (a re-run tries it again)."""
    (out / FAILED).mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / FAILED / f"{task.id}.json", {"id": task.id, "task": task.to_dict(), "error": error,
                                                  "traceback": traceback})
