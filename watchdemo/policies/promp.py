"""ProMP: a probabilistic movement primitive of the demos' tool paths, conditioned on each episode's start and goal.

The classic few-demo learner for goal generalisation (Paraschos et al., "Probabilistic movement
primitives", NIPS 2013), from ``movement_primitives.promp.ProMP``:

* Fit: each demo's tool path from its start to its release is one sample, resampled to
  :data:`PHASE_POINTS` points evenly along its length (phase = the fraction of the path
  travelled, so that the demos' lifts and reaches line up however fast each was made);
  ``imitate`` (expectation-maximisation) learns a Gaussian over the weights of ``promp_weights``
  radial basis functions per axis. To its covariance a smooth prior is added (a squared-exponential
  kernel over the basis centres, :data:`PRIOR_STD`, :data:`PRIOR_LENGTH`): six demos that share
  their start and whose goals lie at one depth give no way to move the start or the goal's depth,
  and conditioning then bends the path through chance correlations. Kept with it: the demos' pace
  (the mean fraction of the path travelled after each control step) and their mean release point
  relative to their goal.
* Condition: on the episode's start at phase 0 and on its release point (the goal plus that
  offset) at phase 1, each with :data:`CONDITION_STD` of slack; the conditional mean is the path,
  travelled at the demos' pace. Correlations the demos share carry the rest of the path along (a
  higher goal, a higher arc).
* Act: that path, one point per control step, followed closed loop by the env's
  :class:`~watchdemo.envs.controllers.PathFollower` (each step aims from where the tool is), then
  the release.

On the virtual demos and ``uniform:50`` (clean), phase by time instead of by length placed 74 %
(not 82 %), and no prior 50 % (``experiments/learning_task.py`` has the full comparison). Nothing
is trained by gradient: ``train`` fits in a second, and the run folder holds ``config.json`` and
``promp.json`` (the weight mean and covariance, the basis size, the pace and the release offset),
plain JSON, so loading a run runs no code.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from watchdemo.core.errors import UserError
from watchdemo.core.files import atomic_write_json
from watchdemo.core.paths import along_length, cumulative_length
from watchdemo.policies import runs
from watchdemo.policies.augment import release_path
from watchdemo.policies.config import TrainConfig
from watchdemo.policies.learner import Learner

#: The run file of a ProMP run.
PROMP_FILE = "promp.json"
FORMAT = "watchdemo-promp-1"
#: Points each demo is resampled to (evenly along its length) before fitting.
PHASE_POINTS = 50
#: Points a conditioned path is drawn at before it is laid out at the demos' pace.
DENSE_POINTS = 200
#: Standard deviation (m) and length (in phase) of the smooth prior added to the weight covariance.
PRIOR_STD = 0.03
PRIOR_LENGTH = 0.3
#: Standard deviation (m) of the start and release points the ProMP is conditioned on.
CONDITION_STD = 0.002
#: Steps kept free after the release, so the cube can settle before the horizon.
SETTLE_STEPS = 6


def smooth_prior(weights_per_axis: int) -> np.ndarray:
    """The prior covariance added to the weights': a squared-exponential kernel over the basis centres, per axis."""
    centres = np.linspace(0.0, 1.0, weights_per_axis)
    kernel = PRIOR_STD**2 * np.exp(-((centres[:, None] - centres[None, :]) ** 2) / (2 * PRIOR_LENGTH**2))
    return np.kron(np.eye(3), kernel)


def pace(paths: list[np.ndarray], steps: int) -> np.ndarray:
    """Mean fraction of its length each path has travelled after each of ``steps`` evenly spaced times, 0 to 1."""
    fractions = []
    for path in paths:
        along = cumulative_length(path)
        fractions.append(np.interp(np.linspace(0.0, 1.0, steps), np.linspace(0.0, 1.0, len(path)), along / along[-1]))
    return np.mean(fractions, axis=0)


class ShelfProMP:
    """A fitted ProMP over tool paths, with the demos' pace and release offset.

    Attributes:
        promp: the ``movement_primitives`` ProMP (3 dimensions), phase = fraction of the path.
        pace: ``(T,)`` the fraction of the path travelled after each control step (0 first, 1 last).
        release_offset: ``(3,)`` mean of the demos' release point minus their goal.
    """

    def __init__(self, promp: Any, pace: np.ndarray, release_offset: np.ndarray) -> None:
        self.promp = promp
        self.pace = np.asarray(pace, dtype=float)
        self.release_offset = np.asarray(release_offset, dtype=float)

    @classmethod
    def fit(cls, trajectories: list, weights_per_axis: int, horizon: int) -> ShelfProMP:
        """Fit to ``imitation`` demo trajectories (flattened observations) of an env with ``horizon`` steps.

        Raises:
            UserError: fewer than two demos move the cube before letting it go.
        """
        from movement_primitives.promp import ProMP

        from watchdemo.policies import layout

        moving = [t for t in trajectories if cumulative_length(release_path(t))[-1] > 0]
        if len(moving) < 2:
            raise UserError("a ProMP needs at least two demos that move the cube before letting it go")
        paths = [release_path(t) for t in moving]
        goals = np.array([t.obs[0, layout.DESIRED] for t in moving], dtype=float)
        samples = np.stack([along_length(path, np.linspace(0.0, 1.0, PHASE_POINTS)) for path in paths])
        promp = ProMP(n_dims=3, n_weights_per_dim=weights_per_axis)
        promp.imitate(np.tile(np.linspace(0.0, 1.0, PHASE_POINTS), (len(paths), 1)), samples)
        promp.from_weight_distribution(promp.weight_mean, promp.weight_cov + smooth_prior(weights_per_axis))
        steps = min(int(np.median([len(path) for path in paths])), horizon - SETTLE_STEPS)
        offset = np.mean([path[-1] - goal for path, goal in zip(paths, goals)], axis=0)
        return cls(promp, pace(paths, steps), offset)

    def path(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The conditional mean path from ``start`` to ``goal``'s release point, one point per control step."""
        variance = CONDITION_STD**2 * np.eye(3)
        release = np.asarray(goal, dtype=float) + self.release_offset
        conditioned = self.promp.condition_position(np.asarray(start, dtype=float), y_cov=variance, t=0.0)
        conditioned = conditioned.condition_position(release, y_cov=variance, t=1.0)
        return along_length(conditioned.mean_trajectory(np.linspace(0.0, 1.0, DENSE_POINTS)), self.pace)

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "weights_per_axis": int(self.promp.n_weights_per_dim),
            "weight_mean": self.promp.weight_mean.tolist(),
            "weight_cov": self.promp.weight_cov.tolist(),
            "pace": self.pace.tolist(),
            "release_offset": self.release_offset.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: Path) -> ShelfProMP:
        """Rebuild from :meth:`to_dict`'s JSON.

        Raises:
            UserError: the JSON is not a ProMP this module wrote.
        """
        from movement_primitives.promp import ProMP

        try:
            if data["format"] != FORMAT:
                raise ValueError(f"format {data['format']!r}")
            per_axis = int(data["weights_per_axis"])
            mean, cov = np.asarray(data["weight_mean"], dtype=float), np.asarray(data["weight_cov"], dtype=float)
            if mean.shape != (3 * per_axis,) or cov.shape != (3 * per_axis, 3 * per_axis):
                raise ValueError(f"weights of shape {mean.shape} and {cov.shape} for {per_axis} per axis")
            steps = np.asarray(data["pace"], dtype=float)
            if steps.ndim != 1 or len(steps) < 2 or np.any(np.diff(steps) < 0):
                raise ValueError("its pace is not a rising sequence")
            promp = ProMP(n_dims=3, n_weights_per_dim=per_axis).from_weight_distribution(mean, cov)
            return cls(promp, steps, np.asarray(data["release_offset"], dtype=float).reshape(3))
        except (KeyError, TypeError, ValueError) as error:
            raise UserError(f"{where} is not a watchdemo ProMP ({error}): retrain the run") from None


def train_promp(config: TrainConfig, trajectories: list, out: Path) -> dict[str, Any]:
    """Fit the ProMP of ``config`` to the demos and save it into run folder ``out``; return the summary's additions."""
    from watchdemo.envs import make_env

    env = make_env(flatten=True)
    horizon = env.unwrapped.horizon
    env.close()
    promp = ShelfProMP.fit(trajectories, config.promp_weights, horizon)
    atomic_write_json(out / PROMP_FILE, promp.to_dict())
    return {"demos_used": len(trajectories), "path_steps": len(promp.pace)}


class ProMPLearner(Learner):
    """``--algo promp``: fit the ProMP to the demos as they were recorded (no relabelling)."""

    needs_demos = True
    relabels_demos = False

    def fit(self, demos: list, done: int) -> dict[str, Any]:
        return {**train_promp(self.config, demos, self.out), "timesteps": 0}


def load_controller(run: Path, env: Any) -> Any:
    """The ProMP of ``run`` as a controller for the Dict-observation ``env``: plan from each episode's start, follow."""
    from watchdemo.envs.controllers import PathFollower

    path = Path(run) / PROMP_FILE
    promp = ShelfProMP.from_dict(runs.read_json(path), path)
    return PathFollower(promp.path, env.unwrapped.step_length, env.unwrapped.horizon)
