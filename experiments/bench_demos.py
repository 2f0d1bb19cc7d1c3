"""How long ``demos build`` takes per minute of recording, and how long the pose model takes to load.

Simulates shelf sessions of the six demo goals (about 50 s each), writes them as MCAP files the
way the recorder does, then times :func:`watchdemo.demos.dataset.build_demos` on them (reading,
calibration, segmentation, pose with MC dropout, retargeting and replay in MuJoCo), and saving
(trajectories, manifest) with and without the 3-D plot. The one-time model load is timed apart.
Prints the figures and writes them to ``experiments/results/bench_demos.json``.

    .venv/bin/python experiments/bench_demos.py [--sessions 3] [--mc-samples 30]
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import torch

from watchdemo.demos.dataset import build_demos, save_demos
from watchdemo.pose.inference import OFFLINE_MC_SAMPLES, PosePredictor
from watchdemo.sim.virtual_session import make_session

RESULTS = Path(__file__).with_name("results") / "bench_demos.json"


def write_session(path: Path, seed: int) -> float:
    """Write one virtual shelf session without markers; return its length in seconds."""
    session = make_session(task="shelf", seed=seed)
    session.write_recording(path, events=False)
    return float(session.send_time_s[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=3, help="virtual sessions to build from (default: 3)")
    parser.add_argument("--mc-samples", type=int, default=OFFLINE_MC_SAMPLES, help="MC-dropout samples per datagram")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default: 1)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    start = time.perf_counter()
    predictor = PosePredictor.load()
    load_s = time.perf_counter() - start

    with tempfile.TemporaryDirectory() as folder:
        paths = [Path(folder) / f"s{seed}.mcap" for seed in range(args.sessions)]
        minutes = sum(write_session(path, seed) for seed, path in enumerate(paths)) / 60.0
        warm = build_demos(paths[:1], None, predictor=predictor, mc_samples=args.mc_samples)  # imports, MuJoCo
        save_demos(warm, Path(folder) / "warm", plot=True)  # imports of the writers and matplotlib
        start = time.perf_counter()
        demo_set = build_demos(paths, None, predictor=predictor, mc_samples=args.mc_samples)
        build_s = time.perf_counter() - start
        start = time.perf_counter()
        save_demos(demo_set, Path(folder) / "demos", plot=False)
        save_s = time.perf_counter() - start
        start = time.perf_counter()
        save_demos(demo_set, Path(folder) / "demos_plot", plot=True)
        save_plot_s = time.perf_counter() - start

    summary = demo_set.summary()
    results = {
        "command": f"experiments/bench_demos.py --sessions {args.sessions} --mc-samples {args.mc_samples} --threads {args.threads}",
        "machine": f"{platform.processor() or platform.machine()}, torch threads {args.threads}",
        "recording_minutes": round(minutes, 3),
        "demos": summary["demos"],
        "replay_success": summary["replay_success"],
        "model_load_s": round(load_s, 3),
        "build_s": round(build_s, 3),
        "build_s_per_recording_minute": round(build_s / minutes, 3),
        "save_s": round(save_s, 3),
        "save_with_plot_s": round(save_plot_s, 3),
        "total_s_per_recording_minute": round((build_s + save_plot_s) / minutes, 3),
    }
    for key, value in results.items():
        print(f"{key:>30}: {value}")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
