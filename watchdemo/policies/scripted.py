"""The scripted via-point expert as a run: nothing to learn; ``eval`` runs it from the run's config."""

from __future__ import annotations

from typing import Any

from watchdemo.policies.learner import Learner


class Scripted(Learner):
    def fit(self, demos: list, done: int) -> dict[str, Any]:
        return {"timesteps": 0}
