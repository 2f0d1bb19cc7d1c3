"""The grid of a sweep: which runs to train and in which settings to evaluate each.

A :class:`Task` is one training run (a learner or ablation variant, a seed, its demos, its budget)
and the evaluation settings it is scored in. :func:`build_grid` crosses the sweep's options and
drops what a learner ignores: ``scripted`` trains nothing (one seed, no demos, no budget), ``promp``
is the same whatever the seed (one seed, no budget), ``bc``
takes no env steps (no budget), ``ppo`` learns from no demos; so no run is trained twice. Each task
has a readable :attr:`Task.id` that ends in a hash of everything that decides its result (the full
:class:`TrainConfig`, the demos' SHA-256, the settings), so a re-run finds its finished tasks and a
changed default or demos folder starts new ones.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from typing import Any

from watchdemo.core.errors import UserError
from watchdemo.policies.config import TrainConfig
from watchdemo.policies.train import LEARNERS

#: Learner or variant name -> TrainConfig settings. The four learners, then the ablations of
#: ``experiments/learning_task.py``: "gail" is the default configuration, each "gail-no-*" switches
#: one aid off, each "gail+*" switches an extra one on.
VARIANTS: dict[str, dict[str, Any]] = {
    "gail": {},
    "bc": {"algo": "bc"},
    "ppo": {"algo": "ppo"},
    "promp": {"algo": "promp"},
    "scripted": {"algo": "scripted"},
    "gail-no-task-term": {"task_weight": 0.0},
    "gail-task-xy": {"task_axes": "xy"},
    "gail-no-relabel": {"relabel": "none"},
    "gail-plain": {
        "task_weight": 0.0, "relabel": "none", "normalize": False, "warm_start_epochs": 0,
        "task_clearance": 0.0, "collision_penalty": 0.0, "success_bonus": 0.0,
    },
    "gail+hindsight": {"relabel": "hindsight+shift"},
    "gail-no-normalize": {"normalize": False},
    "gail-no-warm-start": {"warm_start_epochs": 0},
    "gail-no-carry": {"task_clearance": 0.0},
    "gail-no-outcome": {"collision_penalty": 0.0, "success_bonus": 0.0},
    "gail-previous-defaults": {"task_clearance": 0.0, "collision_penalty": 0.0, "success_bonus": 0.0},
    "gail+lift": {"demo_lift": 0.008},
    "bc-no-relabel": {"algo": "bc", "relabel": "none"},
}
#: Learners that learn from demos, and those that take env steps (the rest ignore a budget).
USES_DEMOS = tuple(name for name, learner in LEARNERS.items() if learner.needs_demos)
#: Learners that train for a budget of env steps (the ones a checkpoint resumes).
USES_TIMESTEPS = tuple(name for name, learner in LEARNERS.items() if learner.resumable)
#: Learners that give the same run whatever the seed: trained with the first seed only.
DETERMINISTIC = ("promp", "scripted")
#: TrainConfig fields that have their own sweep option, so ``--set`` may not touch them.
OWN_OPTIONS = ("algo", "seed", "timesteps")

#: An evaluation setting: (goal set, perturbed).
Setting = tuple[str, bool]


def algo_of(variant: str) -> str:
    """The learner a variant trains (``gail`` unless its settings name another)."""
    return VARIANTS[variant].get("algo", "gail")


@dataclasses.dataclass(frozen=True)
class Task:
    """One training run of a sweep and the settings it is evaluated in."""

    variant: str  #: a key of :data:`VARIANTS`
    seed: int
    timesteps: int | None  #: GAIL/PPO budget; None for learners that take no env steps
    demos: str | None  #: the demos' source (folder or built-in set); None for learners without demos
    demos_sha256: str | None
    settings: tuple[Setting, ...]
    overrides: tuple[tuple[str, Any], ...] = ()  #: ``--set`` values, sorted by field

    def config(self) -> TrainConfig:
        """The run's :class:`TrainConfig`: the overrides, then the variant's settings, seed and budget."""
        budget = {"timesteps": self.timesteps} if self.timesteps is not None else {}
        return TrainConfig(**{**dict(self.overrides), **VARIANTS[self.variant], "seed": self.seed, **budget})

    @property
    def id(self) -> str:
        """A file-name-safe name: variant, demos, budget, seed, and a hash of all that decides the result."""
        decided = {"variant": self.variant, "config": self.config().to_dict(), "demos_sha256": self.demos_sha256,
                   "settings": [list(s) for s in self.settings]}
        digest = hashlib.sha256(json.dumps(decided, sort_keys=True).encode()).hexdigest()[:10]
        label = re.sub(r"[^A-Za-z0-9_.]+", "_", self.demos.rstrip("/").rsplit("/", 1)[-1]) if self.demos else None
        parts = [self.variant, label, None if self.timesteps is None else str(self.timesteps), f"seed{self.seed}", digest]
        return "-".join(p for p in parts if p)

    def to_dict(self) -> dict[str, Any]:
        """The task as JSON-able values (settings and overrides as lists)."""
        return {**dataclasses.asdict(self), "settings": [list(s) for s in self.settings],
                "overrides": [list(o) for o in self.overrides]}


def evaluation_settings(goals: list[str], perturb: str) -> tuple[Setting, ...]:
    """Each goal set, clean and/or perturbed (``perturb``: ``both``, ``yes`` or ``no``), in that order.

    Raises:
        UserError: a goal set is unknown, or ``perturb`` is none of the three.
    """
    from watchdemo.envs.goals import goal_set

    choices = {"both": (False, True), "no": (False,), "yes": (True,)}
    if perturb not in choices:
        raise UserError(f"--perturb {perturb!r}: use both, yes or no")
    for name in goals:
        goal_set(name)
    return tuple((name, flag) for name in dict.fromkeys(goals) for flag in choices[perturb])


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["n_envs=2", "normalize=false"]`` as TrainConfig values, typed as each field's default.

    Raises:
        UserError: an item is not ``FIELD=VALUE``, names no TrainConfig field (or one with its own
            option), or its value is not of the field's type.
    """
    defaults = TrainConfig().to_dict()
    values: dict[str, Any] = {}
    for item in items:
        name, equals, text = item.partition("=")
        if not equals or name not in defaults or name in OWN_OPTIONS:
            settable = ", ".join(k for k in defaults if k not in OWN_OPTIONS)
            raise UserError(f"--set {item!r}: give FIELD=VALUE with a TrainConfig field ({settable})")
        kind = type(defaults[name])
        try:
            if kind is bool:
                values[name] = {"true": True, "yes": True, "1": True, "false": False, "no": False, "0": False}[text.lower()]
            else:
                values[name] = kind(text)
        except (KeyError, ValueError):
            raise UserError(f"--set {item!r}: {name} takes a {kind.__name__}") from None
    return values


def build_grid(
    variants: list[str],
    seeds: list[int],
    demos: dict[str, str],
    timesteps: list[int],
    settings: tuple[Setting, ...],
    overrides: dict[str, Any] | None = None,
) -> list[Task]:
    """Every task of the sweep, in the order given (variant, then demos, budget, seed), without repeats.

    Args:
        variants: keys of :data:`VARIANTS`.
        seeds: training seeds (``scripted`` uses the first only: it learns nothing).
        demos: source -> SHA-256 of each demos set (:attr:`Demonstrations.digest`).
        timesteps: GAIL/PPO budgets.
        settings: from :func:`evaluation_settings`.
        overrides: TrainConfig values for every task (from :func:`parse_overrides`).

    Raises:
        UserError: an unknown variant; demos needed but none given; a config TrainConfig refuses.
    """
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise UserError(f"unknown learner {unknown[0]!r}: use one of {', '.join(VARIANTS)}")
    fixed = tuple(sorted((overrides or {}).items()))
    tasks: dict[Task, None] = {}
    for variant in variants:
        algo = algo_of(variant)
        if algo in USES_DEMOS and not demos:
            raise UserError(f"{variant} learns from demos: give --demos DEMOS")
        for source, digest in demos.items() if algo in USES_DEMOS else [(None, None)]:
            for budget in timesteps if algo in USES_TIMESTEPS else [None]:
                for seed in seeds if algo not in DETERMINISTIC else seeds[:1]:
                    task = Task(variant, seed, budget, source, digest, settings, fixed)
                    task.config()  # a config TrainConfig refuses is a UserError now, not in a worker
                    tasks[task] = None
    return list(tasks)
