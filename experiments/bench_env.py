"""Benchmark of the shelf-placement env: step rate with random actions, and the baselines' success.

Targets (issue 4): >= 2,000 env steps/s in one process; on ``uniform:100`` the scripted via-point
expert succeeds on >= 95% of goals and the straight line on <= 50%.

Run:  .venv/bin/python experiments/bench_env.py [--steps 20000] [--seed 0]
Writes experiments/results/bench_env.json and prints the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

import watchdemo.envs
from watchdemo.envs.baselines import evaluate_baselines

RESULTS = Path(__file__).with_name("results") / "bench_env.json"


def steps_per_second(flatten: bool, steps: int, seed: int, never_release: bool = False) -> float:
    """Env steps per second with random actions, resets included (one process, one env).

    Random actions let go of the cube on their first positive release value, after which the arm
    holds still and no IK runs; ``never_release`` keeps the arm moving (IK every step), the
    costlier case a learner sees early in training.
    """
    env = watchdemo.envs.make_env(goals="uniform:50", seed=seed, flatten=flatten)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    actions = np.array([env.action_space.sample() for _ in range(steps)])
    if never_release:
        actions[:, 3] = -1.0
    label = f"{'flat' if flatten else 'dict'}{', moving' if never_release else ''}"
    started = time.perf_counter()
    for action in tqdm(actions, desc=f"random steps ({label})", unit="step"):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - started)
    env.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="random-action steps to time")
    parser.add_argument("--seed", type=int, default=0, help="seed of the goal draw, resets and actions")
    args = parser.parse_args()

    results = {
        "steps_per_second_flat": steps_per_second(True, args.steps, args.seed),
        "steps_per_second_dict": steps_per_second(False, args.steps, args.seed),
        "steps_per_second_flat_never_release": steps_per_second(True, args.steps, args.seed, never_release=True),
        "baselines_uniform_100": evaluate_baselines("uniform:100", seed=args.seed),
        "steps": args.steps,
        "seed": args.seed,
        "machine": platform.processor() or platform.machine(),
        "load_average_1min": os.getloadavg()[0],
        "cpu_count": os.cpu_count(),
    }
    results["targets_met"] = {
        "steps_per_second>=2000": results["steps_per_second_flat"] >= 2000,
        "viapoint>=0.95": results["baselines_uniform_100"]["viapoint"]["success_rate"] >= 0.95,
        "straight<=0.50": results["baselines_uniform_100"]["straight"]["success_rate"] <= 0.50,
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    print(f"env steps/s (flattened, random actions): {results['steps_per_second_flat']:.0f}")
    print(f"env steps/s (dict obs, random actions):  {results['steps_per_second_dict']:.0f}")
    print(f"env steps/s (flattened, never released): {results['steps_per_second_flat_never_release']:.0f}")
    print(f"(load average {results['load_average_1min']:.1f} on {results['cpu_count']} cores while timing)")
    for name, stats in results["baselines_uniform_100"].items():
        print(f"{name:>9} on uniform:100: success {stats['success_rate']:.0%}, collisions {stats['collision_rate']:.0%}")
    print(f"targets met: {results['targets_met']}")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
