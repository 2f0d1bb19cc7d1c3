"""Run folders hold no pickle: loading one never runs code, and a fresh run acts as the policy it saved.

The attack: a pickle whose ``__reduce__`` touches a marker file, planted in a real run's files.
The payload is shown to work (unpickled, and read by the old loaders, it does create the marker),
so the tests that find no marker could have found one.
"""

from __future__ import annotations

import pathlib
import pickle
import shutil

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize
from test_policies_cli import one_line_error
from test_policies_train import TINY

from watchdemo.cli import main
from watchdemo.envs import make_env
from watchdemo.policies import runs
from watchdemo.policies.config import TrainConfig
from watchdemo.policies.demos import load_demonstrations
from watchdemo.policies.learner import make_venv, new_model, save_artifacts
from watchdemo.policies.train import prepare_run, train

ONE_ROUND = {**TINY, "timesteps": 80}
#: The files ``watchdemo eval`` reads from a normalised GAIL run; it needs none of the others.
EVAL_READS = (runs.CONFIG, runs.POLICY, runs.POLICY_SPEC, runs.NORMALIZER)


class Payload:
    """Unpickled, it creates ``marker``: any code could run in its place."""

    def __init__(self, marker: pathlib.Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (pathlib.Path.touch, (self.marker,))


def plant(path: pathlib.Path, marker: pathlib.Path) -> None:
    """Replace ``path`` with a pickle payload: as ``torch.save`` writes it for ``.pt`` files, else plain."""
    if path.suffix == ".pt":
        th.save(Payload(marker), path)
    else:
        path.write_bytes(pickle.dumps(Payload(marker)))


@pytest.fixture(scope="module")
def gail_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "gail"
    train(TrainConfig(algo="gail", normalize=True, **ONE_ROUND), load_demonstrations("scripted"), run)
    return run


@pytest.fixture(scope="module")
def ppo_model(tmp_path_factory):
    """A real PPO policy and its normaliser after one round of training: the in-memory objects a run saves."""
    config = TrainConfig(algo="ppo", normalize=True, **ONE_ROUND)
    normalizer = VecNormalize(make_venv(config), norm_obs=True, norm_reward=False)
    model = new_model(config, normalizer, tmp_path_factory.mktemp("tb"))
    model.learn(config.timesteps)
    return config, model, normalizer


def eval_fails_in_one_line(run, capsys) -> str:
    return one_line_error(capsys, ["eval", "--policy", str(run), "--goals", "uniform:1"])


def test_the_payload_runs_code_when_unpickled(tmp_path):
    marker = tmp_path / "marker"
    plant(tmp_path / "x.pt", marker)
    th.load(tmp_path / "x.pt", weights_only=False)
    assert marker.exists()
    marker.unlink()
    plant(tmp_path / "x.json", marker)
    pickle.loads((tmp_path / "x.json").read_bytes())
    assert marker.exists()


def test_eval_refuses_a_run_with_a_payload_in_every_file(gail_run, tmp_path, capsys):
    run, marker = tmp_path / "run", tmp_path / "marker"
    shutil.copytree(gail_run, run)
    files = [path for path in run.rglob("*") if path.is_file()]
    assert {path.name for path in files} >= {*EVAL_READS, runs.OPTIMIZER, runs.DISCRIMINATOR, runs.PROGRESS}
    for path in files:
        plant(path, marker)
    assert "cannot read" in eval_fails_in_one_line(run, capsys)
    assert not marker.exists()


@pytest.mark.parametrize("name", EVAL_READS)
def test_eval_refuses_a_payload_in_any_file_it_reads(name, gail_run, tmp_path, capsys):
    run, marker = tmp_path / "run", tmp_path / "marker"
    shutil.copytree(gail_run, run)
    plant(run / name, marker)
    assert name in eval_fails_in_one_line(run, capsys)
    assert not marker.exists()


def test_eval_never_opens_the_other_files(gail_run, tmp_path, capsys):
    run, marker = tmp_path / "run", tmp_path / "marker"
    shutil.copytree(gail_run, run)
    for path in run.rglob("*"):
        if path.is_file() and path.relative_to(run).as_posix() not in EVAL_READS:
            plant(path, marker)
    assert main(["eval", "--policy", str(run), "--goals", "uniform:1"]) == 0
    assert "gail on uniform:1" in capsys.readouterr().out
    assert not marker.exists()


@pytest.mark.parametrize("name", [runs.POLICY, runs.OPTIMIZER, runs.NORMALIZER, runs.DISCRIMINATOR])
def test_resume_refuses_a_payload_in_the_checkpoint(name, gail_run, tmp_path, capsys):
    run, marker = tmp_path / "run", tmp_path / "marker"
    shutil.copytree(gail_run, run)
    plant(run / runs.CHECKPOINT / name, marker)
    assert name in one_line_error(capsys, ["train", "--resume", "--out", str(run), "--timesteps", "160"])
    assert not marker.exists()


def test_a_fresh_run_acts_as_the_policy_it_saved(ppo_model, tmp_path):
    config, model, normalizer = ppo_model
    run = tmp_path / "run"
    prepare_run(run, config, None, resume=False)
    save_artifacts(run, model, normalizer)
    assert_acts_as(run, model, normalizer)


def test_convert_rewrites_an_old_pickled_run_that_eval_and_resume_refuse(ppo_model, tmp_path, capsys):
    config, model, normalizer = ppo_model
    run, marker = tmp_path / "run", tmp_path / "marker"
    prepare_run(run, config, None, resume=False)
    for folder in (run, run / runs.CHECKPOINT):  # as older watchdemo versions saved runs
        folder.mkdir(exist_ok=True)
        model.save(folder / runs.PICKLED_POLICY)
        normalizer.save(str(folder / runs.PICKLED_NORMALIZER))
    (run / runs.CHECKPOINT / runs.PROGRESS).write_text('{"timesteps": 80}')

    assert f"watchdemo convert {run}" in eval_fails_in_one_line(run, capsys)
    assert f"watchdemo convert {run}" in one_line_error(capsys, ["train", "--resume", "--out", str(run)])
    assert main(["convert", str(run)]) == 0
    assert capsys.readouterr().out.count("converted") == 2
    assert_acts_as(run, model, normalizer)
    assert main(["train", "--resume", "--out", str(run), "--timesteps", "160"]) == 0
    assert runs.read_json(run / runs.CHECKPOINT / runs.PROGRESS) == {"timesteps": 160}

    # The same old files with a payload in them: eval refuses them unread; the old loaders would run it.
    attacked = tmp_path / "attacked"
    prepare_run(attacked, config, None, resume=False)
    model.payload = Payload(marker)  # SB3 pickles what it cannot write as JSON, and unpickles it on load
    model.save(attacked / runs.PICKLED_POLICY)
    del model.payload
    plant(attacked / runs.PICKLED_NORMALIZER, marker)
    assert "watchdemo convert" in eval_fails_in_one_line(attacked, capsys)
    assert "cannot convert" in one_line_error(capsys, ["convert", str(attacked)])  # the planted statistics
    (attacked / runs.PICKLED_NORMALIZER).unlink()
    assert main(["convert", str(attacked)]) == 0  # the payload in the zip's pickled data is never read
    assert not marker.exists()
    PPO.load(attacked / runs.PICKLED_POLICY)  # as SB3 loads it: the payload runs
    assert marker.exists()


def test_convert_help_says_it_runs_nothing_and_refuses_a_run_without_pickle_files(gail_run, capsys):
    with pytest.raises(SystemExit):
        main(["convert", "--help"])
    assert "a crafted file runs no code" in " ".join(capsys.readouterr().out.split())
    assert "nothing to convert" in one_line_error(capsys, ["convert", str(gail_run)])


def assert_acts_as(run: pathlib.Path, model: PPO, normalizer: VecNormalize) -> None:
    """``run``'s loaded controller gives ``model``'s actions, and the saved normaliser is what makes them."""
    env = make_env(flatten=False)
    expected = runs.SB3Controller(model.policy, env.unwrapped.observation_space, normalizer)
    unnormalised = runs.SB3Controller(model.policy, env.unwrapped.observation_space)
    loaded = runs.load_controller(run, env)
    observations = [env.reset(seed=seed)[0] for seed in range(5)]
    for obs in observations:
        np.testing.assert_array_equal(loaded(obs), expected(obs))
    assert any(not np.allclose(loaded(obs), unnormalised(obs)) for obs in observations)
    env.close()
