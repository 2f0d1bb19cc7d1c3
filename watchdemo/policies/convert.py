"""``watchdemo convert``: rewrite an older run's pickle files as the tensors and JSON that runs hold now.

Older watchdemo versions saved the policy as ``policy.zip`` (SB3's ``model.save``) and the
observation statistics as ``vecnormalize.pkl`` (pickle). Loading either the way SB3 does runs
whatever the file asks for, so ``eval`` and ``--resume`` refuse those files; convert reads them
without running anything:

1. The policy: ``policy.zip`` holds the weights and the optimiser's state as ``policy.pth`` and
   ``policy.optimizer.pth`` (``torch.save`` state dicts), read with ``weights_only=True``; the
   network they go into is built from the run's own ``config.json``, so the zip's pickled
   ``data`` entry is never read.
2. The statistics: ``vecnormalize.pkl`` is read by an unpickler that builds numpy arrays and
   nothing else: every other class or function the file names becomes an inert record of the
   arguments and state it was given (:class:`_Record`), from which the mean, variance, count,
   clip and epsilon are taken.

The new files (:mod:`watchdemo.policies.serialization`) are written next to the old ones, in the
run folder and in its checkpoint; the discriminator was a plain state dict all along.
"""

from __future__ import annotations

import io
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from watchdemo.core.errors import UserError, one_line
from watchdemo.envs import make_env
from watchdemo.policies import runs, serialization

#: The only globals a statistics pickle gets for real: what numpy arrays are rebuilt from.
_NUMPY = {
    ("numpy", "dtype"): np.dtype,
    ("numpy", "ndarray"): np.ndarray,
    **{(module, name): getattr(np._core.multiarray, name)
       for module in ("numpy.core.multiarray", "numpy._core.multiarray") for name in ("_reconstruct", "scalar")},
}


class _Record:
    """What any other global of a pickle becomes: called or built, it only keeps what it was given."""

    def __new__(cls, *args: Any, **kwargs: Any) -> _Record:
        record = object.__new__(cls)
        record.args, record.state = args, None
        return record

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        pass

    def __setstate__(self, state: Any) -> None:
        self.state = state


class _InertUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        return _NUMPY.get((module, name)) or type(name, (_Record,), {})


def read_statistics(path: Path) -> dict[str, Any]:
    """The observation statistics of an old ``vecnormalize.pkl``, read without running anything.

    Raises:
        ValueError: the file is not a pickled ``VecNormalize`` with observation statistics.
    """
    with open(path, "rb") as file:
        saved = _InertUnpickler(file).load()
    state = getattr(saved, "state", None)
    stats = state.get("obs_rms") if isinstance(state, dict) else None
    moments = getattr(stats, "state", None)
    if not isinstance(moments, dict) or not {"mean", "var", "count"} <= moments.keys():
        raise ValueError("not a VecNormalize with observation statistics")
    return {"mean": np.asarray(moments["mean"], dtype=np.float64), "var": np.asarray(moments["var"], dtype=np.float64),
            "count": float(moments["count"]), "clip_obs": float(state["clip_obs"]), "epsilon": float(state["epsilon"])}


def convert_run(run: Path) -> list[Path]:
    """Write ``policy.pt``, ``policy.json``, ``optimizer.pt`` and ``normalizer.json`` from the pickle
    files of ``run`` and of its checkpoint; return the folders converted.

    Raises:
        UserError: ``run`` is not a run folder, has no ``policy.zip`` to convert, or its old files
            are not what older versions wrote.
    """
    from watchdemo.policies.learner import new_model

    run = Path(run)
    config = runs.run_config(run)
    folders = [folder for folder in (run, run / runs.CHECKPOINT) if (folder / runs.PICKLED_POLICY).is_file()]
    if not folders:
        raise UserError(f"{run} has no {runs.PICKLED_POLICY}: nothing to convert")
    for folder in folders:
        try:
            venv = DummyVecEnv([lambda: make_env(flatten=True)])
            if (folder / runs.PICKLED_NORMALIZER).is_file():  # first: the policy, written last, marks a complete conversion
                normalizer = VecNormalize(venv, norm_obs=True, norm_reward=False)
                stats = read_statistics(folder / runs.PICKLED_NORMALIZER)
                normalizer.obs_rms.mean, normalizer.obs_rms.var, normalizer.obs_rms.count = stats["mean"], stats["var"], stats["count"]
                normalizer.clip_obs, normalizer.epsilon = stats["clip_obs"], stats["epsilon"]
                serialization.save_normalizer(folder, normalizer)
            policy = new_model(config, venv, run / runs.TENSORBOARD).policy
            with zipfile.ZipFile(folder / runs.PICKLED_POLICY) as archive:
                policy.load_state_dict(th.load(io.BytesIO(archive.read("policy.pth")), weights_only=True))
                policy.optimizer.load_state_dict(th.load(io.BytesIO(archive.read("policy.optimizer.pth")), weights_only=True))
            serialization.save_policy(folder, policy)
        except Exception as error:  # a broken old file fails in any of pickle's, zip's and torch's ways
            raise UserError(f"cannot convert {folder}: {one_line(error)}") from None
    return folders
