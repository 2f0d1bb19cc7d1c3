"""A demos folder runs no code when loaded and trained on: its trajectories' jsonpickle infos are never decoded.

The attack: ``trajectories/`` (imitation's HuggingFace format) stores each step's info as a
jsonpickle string; one that names ``pathlib.Path.touch`` creates a marker file when decoded. The
payload is shown to work, so the test that finds no marker could have found one.
"""

from __future__ import annotations

import json

import numpy as np

from watchdemo.demos.dataset import (
    FORMAT,
    MANIFEST,
    TRAJECTORIES,
    DemoSet,
    load_demos,
    save_demos,
)
from watchdemo.policies.demos import load_demonstrations


def payload(marker) -> str:
    inner = {"py/reduce": [{"py/type": "pathlib.PosixPath"}, {"py/tuple": [str(marker)]}]}
    return json.dumps({"py/reduce": [{"py/function": "pathlib.Path.touch"}, {"py/tuple": [inner]}]})


def test_the_payload_runs_when_jsonpickle_decodes_it(tmp_path):
    import jsonpickle

    jsonpickle.decode(payload(tmp_path / "ran"))
    assert (tmp_path / "ran").exists()


def test_loading_and_training_on_a_crafted_demos_folder_runs_no_code(tmp_path):
    import datasets
    from imitation.data.types import TrajectoryWithRew

    from watchdemo.policies.config import TrainConfig
    from watchdemo.policies.train import train

    demos = load_demonstrations("scripted").trajectories[:2]
    with_rewards = [TrajectoryWithRew(obs=t.obs, acts=t.acts, infos=None, terminal=True,
                                      rews=np.zeros(len(t.acts), np.float32)) for t in demos]
    records = [{"replay_success": True, "goal": t.obs[0, 3:6].tolist()} for t in demos]
    save_demos(DemoSet(with_rewards, {"format": FORMAT, "env": {"dt": 0.1}, "sessions": [], "demos": records}),
               tmp_path / "clean", plot=False)
    marker = tmp_path / "ran"
    crafted = datasets.load_from_disk(str(tmp_path / "clean" / TRAJECTORIES))
    crafted = crafted.map(lambda row: {"infos": [payload(marker)] * len(row["infos"])})
    crafted.save_to_disk(str(tmp_path / "crafted" / TRAJECTORIES))
    (tmp_path / "crafted" / MANIFEST).write_text((tmp_path / "clean" / MANIFEST).read_text())

    loaded = load_demos(tmp_path / "crafted")
    np.testing.assert_array_equal(loaded.trajectories[1].obs, demos[1].obs)  # the numbers come through
    config = TrainConfig(algo="bc", relabel="none", normalize=False, bc_epochs=1, n_envs=1)
    train(config, load_demonstrations(tmp_path / "crafted"), tmp_path / "run")  # BC flattens the demos
    assert (tmp_path / "run" / "policy.pt").is_file() and not marker.exists()
