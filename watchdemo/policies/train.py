"""Train a shelf-placement policy: GAIL (the paper's learner), BC, PPO on the task term, a ProMP, or the scripted expert.

Read :func:`train` top to bottom: make (or reopen) the run folder, relabel the demos, hand them to
the chosen learner (one module each, over :class:`watchdemo.policies.learner.Learner`), write how
it went. The run folder's layout is in :mod:`watchdemo.policies.runs`.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from watchdemo.core.errors import UserError
from watchdemo.core.files import atomic_write_json
from watchdemo.policies import runs
from watchdemo.policies.augment import relabel
from watchdemo.policies.bc import BC
from watchdemo.policies.config import TrainConfig
from watchdemo.policies.demos import Demonstrations
from watchdemo.policies.gail import GAIL
from watchdemo.policies.learner import Learner
from watchdemo.policies.ppo import PPO
from watchdemo.policies.promp import ProMPLearner
from watchdemo.policies.scripted import Scripted

#: The learners, by ``--algo`` name.
LEARNERS: dict[str, type[Learner]] = {"gail": GAIL, "bc": BC, "ppo": PPO, "promp": ProMPLearner, "scripted": Scripted}


def prepare_run(
    out: Path, config: TrainConfig, demos: Demonstrations | None, resume: bool, timesteps: int | None = None
) -> tuple[TrainConfig, int]:
    """Create ``out`` (or reopen it for ``resume``); return the config to use and the steps already done.

    On ``resume`` the run's own config is used; ``timesteps``, if given, replaces its budget (to
    train a finished run for longer).

    Raises:
        UserError: ``out`` is already a run and ``resume`` is off; or there is nothing to resume;
            or the demos differ from the ones the run started with.
    """
    digest = None if demos is None else demos.digest
    if resume:
        saved = runs.read_run(out)
        config = TrainConfig.from_dict({**saved["config"], **({"timesteps": timesteps} if timesteps else {})})
        if saved["demos"]["sha256"] != digest:
            raise UserError(f"{out} was trained on other demos ({saved['demos']['source']}); resume with those")
        if not LEARNERS[config.algo].resumable:
            raise UserError(f"--resume applies to gail and ppo runs; {config.algo} runs train in one go")
        done = runs.checkpoint_steps(out)
        if done:
            runs.refuse_pickled(out, out / runs.CHECKPOINT)
        atomic_write_json(out / runs.CONFIG, {**saved, "config": config.to_dict()})
        return config, done
    if (out / runs.CONFIG).exists():
        raise UserError(f"{out} is already a training run: pass --resume to continue it, or choose another --out")
    if LEARNERS[config.algo].needs_demos and demos is None:
        raise UserError(f"--algo {config.algo} learns from demos: give --demos DEMOS")
    out.mkdir(parents=True, exist_ok=True)
    source = {"source": None if demos is None else demos.source, "count": 0 if demos is None else len(demos.trajectories)}
    atomic_write_json(out / runs.CONFIG, {"config": config.to_dict(), "demos": {**source, "sha256": digest}})
    return config, 0


def train(
    config: TrainConfig,
    demos: Demonstrations | None,
    out: Path,
    resume: bool = False,
    timesteps: int | None = None,
) -> dict[str, Any]:
    """Train (or resume) a run into folder ``out``; return the summary also written to ``out/train.json``.

    ``demos`` are needed by the learners that learn from them (a resumed run must get the same
    demos it started with). On ``resume``, ``config`` is ignored for the run's own, and
    ``timesteps`` (if given) sets a new budget.
    """
    out = Path(out)
    config, done = prepare_run(out, config, demos, resume, timesteps)
    started = time.perf_counter()
    learner = LEARNERS[config.algo](config, out)
    summary: dict[str, Any] = {"algo": config.algo, "seed": config.seed}
    if isinstance(learner, Scripted):  # nothing to learn
        summary.update(learner.fit([], done), seconds=0.0)
        atomic_write_json(out / runs.SUMMARY, summary)
        return summary
    # Demos given to a learner that does not imitate still start its observation statistics.
    trajectories = [] if demos is None else demos.trajectories
    if learner.relabels_demos:
        trajectories = relabel(trajectories, config.relabel, config.demo_lift)
    summary["demos_used"] = len(trajectories)
    figures = learner.fit(trajectories, done)
    seconds = time.perf_counter() - started
    trained = figures.pop("trained_steps", 0)
    summary.update(figures, seconds=round(seconds, 1), steps_per_second=round(trained / seconds, 1) if trained else None)
    atomic_write_json(out / runs.SUMMARY, summary)
    return summary
