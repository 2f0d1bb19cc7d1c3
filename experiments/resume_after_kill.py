"""A GAIL run SIGKILLed halfway and resumed, against the same run uninterrupted: same steps, comparable success.

Both are real ``watchdemo train`` processes with the same settings (default: the learning task's
GAIL on the virtual demos, 200k steps, seed 0), started side by side. The first is killed with
SIGKILL once its checkpoint has passed half the budget and continued with ``watchdemo train
--resume``; then both are evaluated on ``uniform:50`` (``watchdemo eval --json``). A resumed run
does not replay exactly what the killed one would have done (its envs restart and the rollout
under way is lost), so the figure to compare is the success rate, against the seed-to-seed spread
of ``learning_task_200k.md``.

    .venv/bin/python experiments/resume_after_kill.py                  # 200k steps: ~10-20 min on 2 shared cores
    .venv/bin/python experiments/resume_after_kill.py --timesteps 60000
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from watchdemo.policies import runs

RESULTS = Path(__file__).parent / "results" / "resume_after_kill.json"
WATCHDEMO = [sys.executable, "-m", "watchdemo.cli"]


def progress(run: Path) -> int:
    """Steps in the run's checkpoint so far (read without touching a run that is still writing)."""
    path = run / runs.CHECKPOINT / runs.PROGRESS
    try:
        return int(json.loads(path.read_text())["timesteps"])
    except (OSError, ValueError, KeyError):
        return 0


def evaluate(run: Path) -> dict:
    result = subprocess.run([*WATCHDEMO, "eval", "--policy", str(run), "--goals", "uniform:50", "--json"],
                            capture_output=True, text=True, check=True)
    return json.loads(result.stdout.splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=200_000, help="GAIL budget (default 200000)")
    parser.add_argument("--checkpoint-every", type=int, default=20_000, help="(default 20000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=RESULTS, help=f"JSON results (default: {RESULTS})")
    args = parser.parse_args()
    options = ["--algo", "gail", "--demos", "virtual", "--timesteps", str(args.timesteps), "--seed", str(args.seed),
               "--checkpoint-every", str(args.checkpoint_every)]
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        killed, whole = Path(tmp) / "killed", Path(tmp) / "whole"
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        uninterrupted = subprocess.Popen([*WATCHDEMO, "train", *options, "--out", str(whole)], **quiet)
        victim = subprocess.Popen([*WATCHDEMO, "train", *options, "--out", str(killed)], **quiet)
        while progress(killed) < args.timesteps // 2:
            if victim.poll() is not None:
                raise SystemExit(f"the run to kill ended first ({victim.returncode})")
            time.sleep(0.5)
        victim.send_signal(signal.SIGKILL)
        victim.wait()
        at_kill = runs.checkpoint_steps(killed)
        subprocess.run([*WATCHDEMO, "train", "--resume", "--out", str(killed)], check=True, **quiet)
        if uninterrupted.wait() != 0:
            raise SystemExit("the uninterrupted run failed")
        result = {"timesteps": args.timesteps, "seed": args.seed, "killed_at_checkpoint": at_kill}
        for name, run in (("resumed", killed), ("uninterrupted", whole)):
            summary = evaluate(run)
            result[name] = {
                "steps": runs.read_json(run / runs.SUMMARY)["timesteps"],
                **{key: summary[key] for key in ("success_rate", "placement_error_cm_median", "collision_rate", "dtw")},
            }
    result["seconds"] = round(time.perf_counter() - started)
    for name in ("resumed", "uninterrupted"):
        figures = result[name]
        print(f"{name:13}: {figures['steps']} steps, {figures['success_rate']:.0%} placed on uniform:50, median error "
              f"{figures['placement_error_cm_median']:.2f} cm, collisions {figures['collision_rate']:.0%}")
    print(f"killed with SIGKILL at checkpoint {at_kill}; {result['seconds'] / 60:.0f} min")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"benchmark": "resume_after_kill", "cpu_count": os.cpu_count(), **result}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
