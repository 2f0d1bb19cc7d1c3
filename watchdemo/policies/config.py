"""The full configuration of a training run, saved as JSON in the run folder.

Defaults are the settings the benchmarks (``experiments/learning_task.py``) found to work; each aid
that few-demo GAIL needs is one explicit field, so that a run says exactly what helped it.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from watchdemo.core.errors import UserError

#: Learners that ``watchdemo train --algo`` knows.
ALGOS = ("gail", "bc", "ppo", "promp", "scripted")


@dataclasses.dataclass
class TrainConfig:
    """Everything that decides a training run.

    Attributes:
        algo: ``gail`` (GAIL with a PPO generator), ``bc`` (behaviour cloning), ``ppo`` (PPO on the
            task term alone, no demos), ``promp`` (a ProMP of the demos' paths, conditioned on each
            episode's start and goal; fitted to the demos as given, no relabelling) or ``scripted``
            (the via-point expert; nothing is trained).
        timesteps: env steps of GAIL or PPO training.
        seed: seeds the networks, the envs' resets and the training goal draw's order.
        task_weight: weight of the dense task term ``-w * |cube - goal|`` (m) added to the GAIL
            generator's reward every step (0 = plain GAIL); PPO's whole reward.
        task_axes: the distance of the task term: ``xyz`` or ``xy`` (horizontal only: the board
            sets the height).
        task_clearance: height (m) above the goal that the task term pulls the cube to while it
            is still held (the carry point; 0 = the goal itself). Once let go, the goal.
        collision_penalty: subtracted from the generator's (or PPO's) reward on the step the arm
            or the cube first strikes the shelf (0 = none).
        success_bonus: added on the last step of a successful episode (0 = none).
        warm_start_epochs: behaviour-cloning epochs on the demos before GAIL (0 = none); it is what
            teaches the generator to let go at all (without it, early random releases drop the cube
            and PPO learns never to release).
        relabel: goal relabelling of the demos: ``none``, ``hindsight`` (goal = where the cube came
            to rest), ``shift`` (replayed copies bent towards shifted goals) or ``hindsight+shift``.
        demo_lift: with ``shift`` relabelling, the shifted copies' paths are raised by up to this
            much (m) at the release point, and a lifted unshifted copy of each demo is added: demos
            that carry the cube in well clear of the board (0 = as demonstrated).
        normalize: standardise the policy's observations (SB3 ``VecNormalize``, statistics first
            taken from the demos, then updated during RL) and the discriminator's inputs.
        bc_epochs: epochs of ``--algo bc`` training.
        promp_weights: radial basis functions per axis of ``--algo promp``.
        n_envs: parallel envs collecting generator experience.
        vec_env: ``dummy`` (all envs in this process) or ``subproc`` (one process each).
        train_goals: goal set the training envs draw from (never the eval goals' draw).
        train_goal_seed: seed of that draw.
        train_perturb: share of the training episodes run in the perturbed setting (action noise
            and moved starts, as ``eval --perturb`` has them), so the policy learns to recover.
            Measured with checkpoint selection, GAIL on the quickstart's demos (seeds 0-2; the share
            chosen on the validation draw, goal seed 7): on fresh goal draws 101/202/303 it placed
            95.5% clean and 90.5% perturbed with 0, 99.0% and 93.0% with 0.3, 99.8% and 94.0% with
            0.5 (404/505/606: 99.7% and 95.0%; ``experiments/results/fresh_goals*.json``). Without
            selection, one final checkpoint each, 0.5 had measured worse (94.7%, 83.5%), a draw of
            the checkpoint lottery that selection takes out.
        n_steps: PPO rollout steps per env per update (a multiple of the 40-step horizon).
        batch_size: PPO minibatch size.
        n_epochs: PPO epochs per update.
        learning_rate: PPO and BC learning rate.
        gamma: PPO discount.
        ent_coef: PPO entropy bonus.
        demo_batch_size: expert transitions per discriminator batch (capped at the demos' size).
        disc_updates: discriminator updates per GAIL round (one round = ``n_envs * n_steps`` steps).
        disc_learning_rate: discriminator learning rate.
        checkpoint_every: env steps between checkpoints (for ``--resume``).
        select_best: score every checkpoint on validation goals of its own, clean and perturbed, and
            make the best one the run's policy (:mod:`watchdemo.policies.selection`); resumable
            learners only (GAIL, PPO).
    """

    algo: str = "gail"
    timesteps: int = 600_000
    seed: int = 0
    task_weight: float = 3.0
    task_axes: str = "xyz"
    task_clearance: float = 0.008
    collision_penalty: float = 10.0
    success_bonus: float = 10.0
    warm_start_epochs: int = 50
    relabel: str = "shift"
    demo_lift: float = 0.0
    normalize: bool = True
    bc_epochs: int = 100
    promp_weights: int = 10
    n_envs: int = 8
    vec_env: str = "dummy"
    train_goals: str = "uniform:1000"
    train_goal_seed: int = 1000
    train_perturb: float = 0.5
    n_steps: int = 120
    batch_size: int = 240
    n_epochs: int = 5
    learning_rate: float = 3e-4
    gamma: float = 0.95
    ent_coef: float = 0.0
    demo_batch_size: int = 240
    disc_updates: int = 4
    disc_learning_rate: float = 3e-4
    checkpoint_every: int = 50_000
    select_best: bool = True

    def __post_init__(self) -> None:
        from watchdemo.envs.goals import goal_set
        from watchdemo.policies.augment import RELABEL_MODES

        goal_set(self.train_goals, seed=self.train_goal_seed)  # a bad set name is a UserError
        if not 0.0 <= self.train_perturb <= 1.0:
            raise UserError(f"train_perturb must be a share between 0 and 1, not {self.train_perturb}")

        if self.algo not in ALGOS:
            raise UserError(f"unknown algo {self.algo!r}: use one of {', '.join(ALGOS)}")
        if self.relabel not in RELABEL_MODES:
            raise UserError(f"unknown relabelling {self.relabel!r}: use one of {', '.join(RELABEL_MODES)}")
        if self.task_axes not in ("xy", "xyz"):
            raise UserError(f"unknown task axes {self.task_axes!r}: use 'xy' or 'xyz'")
        if self.vec_env not in ("dummy", "subproc"):
            raise UserError(f"unknown vec env {self.vec_env!r}: use 'dummy' or 'subproc'")
        if self.algo in ("gail", "ppo") and self.timesteps < self.round_steps:
            raise UserError(
                f"--timesteps {self.timesteps} is less than one update ({self.round_steps} steps = "
                f"{self.n_envs} envs x {self.n_steps} steps); give more"
            )
        if self.n_envs < 1 or self.bc_epochs < 1 or self.warm_start_epochs < 0:
            raise UserError("n_envs and bc_epochs must be positive, warm_start_epochs at least 0")
        if not 2 <= self.promp_weights <= 40:
            raise UserError(f"--promp-weights {self.promp_weights}: give 2 to 40 basis functions per axis")

    @property
    def round_steps(self) -> int:
        """Env steps per PPO update (one GAIL round)."""
        return self.n_envs * self.n_steps

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in known})
