"""Steps per second with the training envs in the learner's process or in processes of their own.

``watchdemo train --n-envs N --vec-env dummy|subproc`` steps its N envs either all in the training
process (SB3's ``DummyVecEnv``: 1 process) or one process each (``SubprocVecEnv``: N processes).
This measures both ways, with 2 envs (1 process against 2) and with the default 8:

* rollout: env steps per second stepping the envs with random actions, nothing learned;
* GAIL: training env steps per second (default settings, BC warm start off so the time is the
  GAIL loop itself), on the scripted demos;

and checks that the two ways train the same policy from the same seed (same weights). Results:
``experiments/results/bench_vec_env.json``.

    python experiments/bench_vec_env.py [--timesteps 4800]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import torch as th

from watchdemo.policies.config import TrainConfig
from watchdemo.policies.demos import load_demonstrations
from watchdemo.policies.serialization import load_policy
from watchdemo.policies.train import make_venv, train

RESULTS = Path(__file__).with_name("results")
LAYOUTS = [(2, "dummy"), (2, "subproc"), (8, "dummy"), (8, "subproc")]


def rollout_speed(n_envs: int, vec_env: str, steps: int) -> float:
    """Env steps per second of ``n_envs`` envs stepped together with random actions."""
    venv = make_venv(TrainConfig(n_envs=n_envs, vec_env=vec_env))
    venv.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, size=(steps // n_envs, n_envs, 4)).astype(np.float32)
    started = time.perf_counter()
    for action in actions:
        venv.step(action)
    seconds = time.perf_counter() - started
    venv.close()
    return len(actions) * n_envs / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--timesteps", type=int, default=4800, help="GAIL steps per layout (default 4800)")
    args = parser.parse_args()
    demos = load_demonstrations("scripted")
    result: dict = {"cpus": os.cpu_count(), "load_average_before": round(os.getloadavg()[0], 2),
                    "timesteps": args.timesteps, "layouts": {}}
    weights = {}
    with tempfile.TemporaryDirectory() as folder:
        for n_envs, vec_env in LAYOUTS:
            name = f"{n_envs} envs, {vec_env} ({1 if vec_env == 'dummy' else n_envs} process{'es' if vec_env == 'subproc' else ''})"
            rollout = rollout_speed(n_envs, vec_env, steps=4000)
            config = TrainConfig(n_envs=n_envs, vec_env=vec_env, timesteps=args.timesteps, warm_start_epochs=0)
            run = Path(folder) / f"{n_envs}-{vec_env}"
            summary = train(config, demos, run)
            weights[(n_envs, vec_env)] = load_policy(run).state_dict()
            result["layouts"][name] = {"rollout_steps_per_second": round(rollout), "gail_steps_per_second": summary["steps_per_second"]}
            print(f"{name}: rollout {rollout:.0f} steps/s, GAIL {summary['steps_per_second']:.0f} steps/s", flush=True)
    result["same_policy_either_way"] = {
        f"{n} envs": all(th.equal(weights[(n, "dummy")][k], weights[(n, "subproc")][k]) for k in weights[(n, "dummy")])
        for n in sorted({n for n, _ in LAYOUTS})
    }
    result["load_average_after"] = round(os.getloadavg()[0], 2)
    print(f"same weights from dummy and subproc: {result['same_policy_either_way']}")
    (RESULTS / "bench_vec_env.json").write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
