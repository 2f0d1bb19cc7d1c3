"""Keep the checkpoint that places best on validation goals of its own: early stopping for GAIL.

GAIL's generator swings from checkpoint to checkpoint, and more steps do not mend it. On the
quickstart's demos, validated on ``uniform:100`` with goal seed 7 (placed clean / perturbed):
seed 0 at 300k steps 75% / 69%, at 350k 94% / 92%, at 400k 88% / 84%, at 700k 96% / 67%; seed 2 at
400k 50% / 80%, at 600k 100% / 93%, at 700k 83% / 56%. On fresh goal draws (seeds 101, 202, 303,
``experiments/fresh_goals.py``) the three seeds' 400k policies placed 81.8% ± 14.0% clean and
83.7% ± 4.2% perturbed; the checkpoints kept from 600k-step runs 95.5% ± 3.6% and 90.5% ± 1.9%
(99.8% and 94.0% with half the training episodes perturbed, ``TrainConfig.train_perturb``).
So every checkpoint's policy is run on validation goals, clean and
perturbed (:data:`VALIDATION_GOALS`, drawn with :data:`VALIDATION_GOAL_SEED`: a draw that no
reported figure uses), and the best mean success is kept in ``run/best`` (ties: the later one).
When training ends, the best checkpoint's policy is the run's. ``run/selection.json`` lists every
checkpoint's score.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np

from watchdemo.core.files import atomic_path, atomic_write_json, read_json
from watchdemo.policies import runs

#: The validation goals: another draw of the shelf's uniform goals ...
VALIDATION_GOALS = "uniform:100"
#: ... with this seed (``eval`` draws with 0 by default; the fresh-goal figures with 101, 202, 303).
VALIDATION_GOAL_SEED = 7
#: Where the best checkpoint so far is kept, and where every checkpoint's score is listed.
BEST = "best"
SELECTION = "selection.json"


def validation_success(policy: Any, normalizer: Any, goals: np.ndarray, perturb: bool) -> float:
    """Share of ``goals`` the policy places (one episode each, reset seed = the goal's index)."""
    from watchdemo.envs import make_env
    from watchdemo.envs.controllers import run_controller
    from watchdemo.policies.runs import SB3Controller

    env = make_env(goals="demo", flatten=False, perturb=perturb)
    controller = SB3Controller(policy, env.unwrapped.observation_space, normalizer)
    placed = [run_controller(env, controller, goal, seed=index).infos[-1]["is_success"] for index, goal in enumerate(goals)]
    env.close()
    return float(np.mean(placed))


class BestCheckpoint:
    """Scores each checkpoint on the validation goals and keeps the best one's files (see the module docstring)."""

    def __init__(self, run: Path, goals: str = VALIDATION_GOALS, goal_seed: int = VALIDATION_GOAL_SEED) -> None:
        from watchdemo.envs.goals import goal_set

        self.run = run
        self.goals = goal_set(goals, seed=goal_seed)
        self.label = f"{goals} (goal seed {goal_seed})"
        path = run / SELECTION
        self.history: list[dict[str, Any]] = read_json(path)["checkpoints"] if path.is_file() else []

    @property
    def scored_last(self) -> int | None:
        """The step count of the last checkpoint scored (None before any)."""
        return self.history[-1]["timesteps"] if self.history else None

    @property
    def best(self) -> dict[str, Any] | None:
        """The best checkpoint's entry so far (the later of equals), or None before any."""
        return max(reversed(self.history), key=lambda entry: entry["score"], default=None)

    def consider(self, checkpoint: Path, timesteps: int, policy: Any, normalizer: Any) -> None:
        """Score the checkpoint just saved in folder ``checkpoint``; keep a copy if it is the best."""
        clean = validation_success(policy, normalizer, self.goals, perturb=False)
        perturbed = validation_success(policy, normalizer, self.goals, perturb=True)
        entry = {"timesteps": int(timesteps), "clean": clean, "perturbed": perturbed, "score": (clean + perturbed) / 2}
        previous = self.best
        self.history.append(entry)
        if previous is None or entry["score"] >= previous["score"]:
            with atomic_path(self.run / BEST) as folder:
                shutil.copytree(checkpoint, folder)
        atomic_write_json(self.run / SELECTION, {"goals": self.label, "best": self.best, "checkpoints": self.history})
        kept = "kept, the best so far" if self.best is entry else f"the best stays at {self.best['timesteps']} steps"
        print(f"\ncheckpoint at {timesteps} steps: {clean:.0%} of the validation goals placed, {perturbed:.0%} perturbed; "
              f"{kept}", file=sys.stderr, flush=True)

    def restore(self) -> dict[str, Any] | None:
        """Make the best checkpoint's policy (and normaliser, discriminator) the run's; return its entry."""
        best = self.best
        if best is None:
            return None
        for name in (runs.POLICY, runs.POLICY_SPEC, runs.NORMALIZER, runs.DISCRIMINATOR):
            if (self.run / BEST / name).is_file():
                shutil.copyfile(self.run / BEST / name, self.run / name)
        return best
