"""The whole pipeline on the virtual watch, as a new user's first run.

1. Record: a virtual person wearing a virtual watch calibrates and demonstrates the six demo
   placements; the watch streams over loopback UDP (:func:`stream_session`, sped up
   :data:`SPEED` times) into the recorder (:class:`Recorder`), each in its own thread, exactly as
   ``watchdemo watch`` and ``watchdemo record`` would.
2. Build the demos from the recording (:func:`watchdemo.demos.dataset.build_demos`: segment,
   pose model, retarget, replay). Where no pose model is installed, the recording's ground-truth
   wrist paths are replayed instead, and the report says so.
3. Train GAIL (:data:`GAIL_TIMESTEPS` steps, the default aids) and BC on those demos.
4. Evaluate both on 50 unseen goals (``uniform:50``), write plots, print a short report.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path
from typing import Any, TextIO

from watchdemo.core.cli_options import positive_int
from watchdemo.core.errors import UserError

#: How much faster than real time the virtual watch plays the session.
SPEED = 4.0
#: GAIL's budget (checkpoints scored on validation goals, the best kept): about 7 minutes at the
#: 1000-1100 steps/s of a shared 2-core machine.
GAIL_TIMESTEPS = 600_000
#: The goal set both policies are evaluated on.
EVAL_GOALS = "uniform:50"
#: Figures of each policy's summary that the JSON report carries.
REPORT_KEYS = ("n_goals", "success_rate", "placement_error_cm_median", "collision_rate", "dtw")


def record_session(out: Path, seed: int, log: TextIO) -> tuple[Path, Path]:
    """Stream a virtual six-demo session over loopback UDP into a recorder; return (session.mcap, truth.npz)."""
    from watchdemo.envs.goals import goal_set
    from watchdemo.record.recorder import Recorder
    from watchdemo.sim.virtual_session import make_session
    from watchdemo.sim.virtual_watch import stream_session

    session = make_session(task="shelf", goals_world=goal_set("demo"), seed=seed)
    mcap, truth = out / "session.mcap", out / "truth.npz"
    session.save_truth(truth)
    metadata = {"subject": f"virtual-{seed}", **session.recording_metadata()}
    recorder = Recorder(mcap, metadata, host="127.0.0.1", port=0)
    stop = threading.Event()
    listener = threading.Thread(target=recorder.run, kwargs={"stop": stop}, daemon=True)
    listener.start()
    seconds = session.send_time_s[-1] / SPEED
    print(f"[1/4] recording six demos from the virtual watch over UDP ({seconds:.0f} s at {SPEED:g}x)", file=log, flush=True)
    try:
        report = stream_session(session, recorder.imu_address, speed=SPEED, seed=seed)
        time.sleep(0.5)  # let the last datagrams arrive
    finally:
        stop.set()
        listener.join(timeout=30)
    status = recorder.status()
    print(f"      sent {report.sent} datagrams, recorded {status.accepted}: {mcap}", file=log, flush=True)
    return mcap, truth


def build(mcap: Path, truth: Path, out: Path, log: TextIO) -> tuple[Any, str]:
    """The demos of the recording, and how they were made (``pose model`` or ``ground truth``)."""
    import numpy as np

    from watchdemo.demos.dataset import build_demos
    from watchdemo.policies.demos import (
        Demonstrations,
        demo_paths,
        load_demonstrations,
        replay_paths,
    )
    from watchdemo.sim.virtual_session import read_truth

    print("[2/4] building the demos: segment, pose model, retarget, replay", file=log, flush=True)
    try:
        build_demos([mcap], out, truth_paths=[truth])
    except UserError as error:
        if "model" not in str(error):
            raise
        print(f"      no pose model ({error}); replaying the recording's true wrist paths instead", file=log)
        data = read_truth(truth)
        paths = demo_paths({k: data[k] for k in ("t", "wrist", "demo")}, data.placement)
        goals = np.array(data["goals_world"])
        return Demonstrations(replay_paths(paths, goals), goals, str(truth), virtual_person=True), "ground truth"
    demos = load_demonstrations(out)
    print(f"      {len(demos.trajectories)} of 6 demos replayed onto their goals: {out}", file=log, flush=True)
    return demos, "pose model"


def run_quickstart(out: Path, seed: int = 0, timesteps: int | None = None, log: TextIO = sys.stderr) -> dict[str, Any]:
    """Run the pipeline into folder ``out``; return the report (also ``out/report.json``)."""
    from watchdemo.core.files import atomic_write_json
    from watchdemo.policies.cli import format_summary, write_plots
    from watchdemo.policies.config import TrainConfig
    from watchdemo.policies.evaluate import evaluate
    from watchdemo.policies.train import train

    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise UserError(f"{out} is not empty: give a new --out folder (or remove this one)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UserError(f"cannot make {out}: {error.strerror or error}") from None
    started = time.perf_counter()
    mcap, truth = record_session(out, seed, log)
    demos, demos_from = build(mcap, truth, out / "demos", log)

    report: dict[str, Any] = {}
    budgets = {"gail": timesteps or GAIL_TIMESTEPS, "bc": 0}
    for step, algo in ((3, "gail"), (3, "bc")):
        print(f"[{step}/4] training {algo}" + (f" for {budgets[algo]} steps" if budgets[algo] else ""), file=log, flush=True)
        config = TrainConfig(algo=algo, seed=seed, **({"timesteps": budgets[algo]} if budgets[algo] else {}))
        train(config, demos, out / algo)
    for algo in ("gail", "bc"):
        print(f"[4/4] evaluating {algo} on {EVAL_GOALS}", file=log, flush=True)
        evaluation = evaluate(out / algo, EVAL_GOALS, demos=demos)
        write_plots(evaluation, out / "plots" / algo)
        summary = evaluation.summary()
        print("      " + format_summary(summary), file=log, flush=True)
        report[algo] = {key: summary[key] for key in REPORT_KEYS}
    report["seconds"] = round(time.perf_counter() - started, 1)
    report["demos_from"] = demos_from
    atomic_write_json(out / "report.json", report)
    print(f"done in {report['seconds'] / 60:.1f} min; plots in {out / 'plots'}, report {out / 'report.json'}", file=log)
    return report


# --------------------------------------------------------------------------------------- command


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``quickstart`` to ``subparsers``."""
    _register_quickstart(subparsers)


def _register_quickstart(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "quickstart",
        help="the whole pipeline on the virtual watch: record six demos, build them, train GAIL and BC, evaluate",
        description=(
            "A first run, end to end, without a watch: a virtual person wearing a virtual watch calibrates and "
            "demonstrates six placements over loopback UDP while the recorder writes them to an MCAP file; "
            "the demos are built from the recording (pose model, retargeting, replay); GAIL and BC are trained "
            "on them and evaluated on 50 unseen goals (uniform:50), with plots. About 8 minutes on 2 cores."
        ),
    )
    parser.add_argument("--out", type=Path, default=Path("quickstart"), help="folder for everything (default ./quickstart)")
    parser.add_argument("--timesteps", type=positive_int, help="GAIL training steps (default: the quickstart budget)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the virtual person and of training (default 0)")
    parser.add_argument("--json", action="store_true", help="print the results as one JSON line, last")
    parser.set_defaults(func=_quickstart)


def _quickstart(args: argparse.Namespace) -> int:
    report = run_quickstart(args.out, seed=args.seed, timesteps=args.timesteps, log=sys.stderr)
    if args.json:
        print(json.dumps(report))
    return 0
