"""``watchdemo convert``: rewrite an older run's pickle files as the tensors and JSON that runs hold now.

Older watchdemo versions saved the policy as ``policy.zip`` (SB3's ``model.save``, which pickles
parts of the model) and the observation statistics as ``vecnormalize.pkl`` (pickle). Unpickling
runs whatever the file asks for, so ``eval`` and ``--resume`` refuse those files, and this module
is the one place in watchdemo that unpickles: convert only runs you made yourself. The new files
(:mod:`watchdemo.policies.serialization`) are written next to the old ones, in the run folder and
in its checkpoint; the discriminator was a plain state dict all along and stays as it is.
"""

from __future__ import annotations

from pathlib import Path

from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from watchdemo.core.errors import UserError, one_line
from watchdemo.envs import make_env
from watchdemo.policies import runs, serialization


def convert_run(run: Path) -> list[Path]:
    """Write ``policy.pt``, ``policy.json``, ``optimizer.pt`` and ``normalizer.json`` from the pickle
    files of ``run`` and of its checkpoint; return the folders converted.

    Raises:
        UserError: ``run`` is not a run folder, or has no ``policy.zip`` to convert.
    """
    run = Path(run)
    runs.read_run(run)
    folders = [folder for folder in (run, run / runs.CHECKPOINT) if (folder / runs.PICKLED_POLICY).is_file()]
    if not folders:
        raise UserError(f"{run} has no {runs.PICKLED_POLICY}: nothing to convert")
    for folder in folders:
        pickled = folder / runs.PICKLED_NORMALIZER
        try:
            if pickled.is_file():  # first: the policy, written last, marks a complete conversion
                venv = DummyVecEnv([lambda: make_env(flatten=True)])
                serialization.save_normalizer(folder, VecNormalize.load(str(pickled), venv))
            serialization.save_policy(folder, PPO.load(folder / runs.PICKLED_POLICY, device="cpu").policy)
        except Exception as error:  # a broken old file fails in any of pickle's, zip's and SB3's ways
            raise UserError(f"cannot convert {folder}: {one_line(error)}") from None
    return folders
