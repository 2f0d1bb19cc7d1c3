"""Training runs end to end with real components: the MuJoCo env, imitation's GAIL and BC, SB3 PPO.

Budgets are tiny (two rounds of 2 envs x 40 steps): these tests check that runs train, save,
load (as tensors and JSON, ``tests/test_run_files.py`` tests that format), checkpoint and resume,
not how well they place cubes (that is ``experiments/learning_task.py``'s job).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from watchdemo.cli import main
from watchdemo.core.errors import UserError
from watchdemo.policies import runs
from watchdemo.policies.config import TrainConfig
from watchdemo.policies.demos import load_demonstrations
from watchdemo.policies.serialization import load_policy
from watchdemo.policies.train import train

TINY = {"n_envs": 2, "n_steps": 40, "batch_size": 40, "timesteps": 160, "checkpoint_every": 80, "bc_epochs": 2,
        "warm_start_epochs": 1, "select_best": False}


@pytest.fixture(scope="module")
def scripted_demos():
    return load_demonstrations("scripted")


def test_gail_run_saves_its_policy_its_config_and_the_demos_hash(tmp_path, scripted_demos):
    config = TrainConfig(algo="gail", normalize=True, **TINY)
    summary = train(config, scripted_demos, tmp_path / "run")
    saved = json.loads((tmp_path / "run" / runs.CONFIG).read_text())
    assert saved["config"] == config.to_dict()
    assert saved["demos"] == {"source": "scripted", "count": 6, "sha256": scripted_demos.digest}
    assert summary["timesteps"] == 160 and summary["demos_used"] > 6  # shift relabelling added copies
    action, _ = load_policy(tmp_path / "run").predict(np.zeros(17, dtype=np.float32), deterministic=True)
    assert action.shape == (4,)
    for name in (runs.OPTIMIZER, runs.NORMALIZER, runs.DISCRIMINATOR, runs.SUMMARY):
        assert (tmp_path / "run" / name).is_file()
    assert list((tmp_path / "run" / runs.TENSORBOARD).glob("events.out.tfevents.*"))


def test_gail_resumes_from_its_checkpoint_and_trains_on(tmp_path, scripted_demos):
    run = tmp_path / "run"
    train(TrainConfig(algo="gail", **TINY), scripted_demos, run)
    progress = json.loads((run / runs.CHECKPOINT / runs.PROGRESS).read_text())
    assert progress["timesteps"] == 160
    first = load_policy(run).state_dict()
    summary = train(TrainConfig(), scripted_demos, run, resume=True, timesteps=320)
    assert summary["timesteps"] == 320
    assert runs.run_config(run).timesteps == 320 and runs.run_config(run).n_envs == 2  # its own settings
    after = load_policy(run).state_dict()
    assert any(not np.allclose(first[k], after[k]) for k in first)


def test_select_best_keeps_the_checkpoint_that_placed_most_validation_goals(tmp_path, scripted_demos):
    from watchdemo.policies.evaluate import evaluate
    from watchdemo.policies.selection import BEST, SELECTION, VALIDATION_GOAL_SEED, VALIDATION_GOALS

    run = tmp_path / "run"
    # A long warm start places a few goals; GAIL at a rash learning rate then unlearns it.
    config = TrainConfig(algo="gail", **{**TINY, "warm_start_epochs": 40, "select_best": True}, learning_rate=3e-3,
                         train_perturb=0.0)
    train(config, scripted_demos, run)
    summary = train(TrainConfig(), scripted_demos, run, resume=True, timesteps=240)  # scores carry on
    selection = json.loads((run / SELECTION).read_text())
    assert [entry["timesteps"] for entry in selection["checkpoints"]] == [80, 160, 240]
    best = max(reversed(selection["checkpoints"]), key=lambda entry: entry["score"])
    assert selection["best"] == best == summary["selected"]
    assert best["timesteps"] < 240, selection  # else this test would not tell kept from last
    assert (run / runs.POLICY).read_bytes() == (run / BEST / runs.POLICY).read_bytes()
    assert (run / runs.POLICY).read_bytes() != (run / runs.CHECKPOINT / runs.POLICY).read_bytes()
    # The run's policy is the kept one: eval on the validation goals finds the score it was kept for.
    clean = evaluate(run, VALIDATION_GOALS, goal_seed=VALIDATION_GOAL_SEED).summary()["success_rate"]
    assert clean == best["clean"] > 0


def test_resume_refuses_other_demos_and_a_new_run_refuses_an_existing_folder(tmp_path, scripted_demos):
    run = tmp_path / "run"
    train(TrainConfig(algo="gail", relabel="none", **TINY), scripted_demos, run)
    with pytest.raises(UserError, match="other demos"):
        train(TrainConfig(), load_demonstrations("virtual"), run, resume=True)
    with pytest.raises(UserError, match="already a training run"):
        train(TrainConfig(algo="gail", **TINY), scripted_demos, run)


def test_bc_learns_the_demos_actions(tmp_path, scripted_demos):
    untrained = TrainConfig(algo="bc", relabel="none", normalize=False, **{**TINY, "bc_epochs": 1})
    trained = TrainConfig(algo="bc", relabel="none", normalize=False, **{**TINY, "bc_epochs": 60})
    errors = []
    for name, config in (("few", untrained), ("many", trained)):
        train(config, scripted_demos, tmp_path / name)
        policy = load_policy(tmp_path / name)
        obs = np.concatenate([t.obs[:-1] for t in scripted_demos.trajectories])
        acts = np.concatenate([t.acts for t in scripted_demos.trajectories])
        predicted, _ = policy.predict(obs, deterministic=True)
        errors.append(np.abs(predicted - acts).mean())
    assert errors[1] < 0.6 * errors[0]


def test_ppo_trains_without_demos_and_scripted_saves_a_config_only_run(tmp_path):
    summary = train(TrainConfig(algo="ppo", **TINY), None, tmp_path / "ppo")
    assert summary["timesteps"] == 160 and (tmp_path / "ppo" / runs.POLICY).is_file()
    train(TrainConfig(algo="scripted"), None, tmp_path / "scripted")
    assert runs.run_config(tmp_path / "scripted").algo == "scripted"
    assert not (tmp_path / "scripted" / runs.POLICY).exists()


@pytest.mark.parametrize("algo", ["gail", "ppo"])
def test_a_run_killed_mid_training_resumes_to_where_it_would_have_ended(algo, tmp_path, capsys):
    """A real ``watchdemo train`` process, SIGKILLed after its first checkpoint; ``--resume`` ends at the
    steps an uninterrupted run of the same settings ends at, and the run evaluates. Checkpoints are
    asked for more often than a round: they still come between rounds, with weights that match."""
    rounds, round_steps = 6, 2 * 120  # --n-envs 2 x the default 120 steps per env
    options = ["--algo", algo, "--demos", "scripted", "--n-envs", "2", "--timesteps", str(rounds * round_steps),
               "--checkpoint-every", "100", "--warm-start-epochs", "1", "--no-select-best"]
    killed = tmp_path / "killed"
    process = subprocess.Popen([sys.executable, "-m", "watchdemo.cli", "train", *options, "--out", str(killed)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 180
    while not (killed / runs.CHECKPOINT / runs.PROGRESS).is_file():
        assert process.poll() is None and time.monotonic() < deadline, "training ended before its first checkpoint"
        time.sleep(0.01)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    at_kill = runs.checkpoint_steps(killed)
    assert 0 < at_kill < rounds * round_steps and at_kill % round_steps == 0  # a whole number of rounds
    assert not (killed / runs.SUMMARY).exists()
    checkpointed = load_policy(killed / runs.CHECKPOINT).state_dict()

    assert main(["train", "--resume", "--out", str(killed)]) == 0
    assert main(["train", *options, "--out", str(tmp_path / "whole")]) == 0
    capsys.readouterr()
    for run in (killed, tmp_path / "whole"):
        assert runs.read_json(run / runs.SUMMARY)["timesteps"] == rounds * round_steps
        assert runs.checkpoint_steps(run) == rounds * round_steps
    assert json.loads((killed / runs.SUMMARY).read_text())["steps_per_second"] is not None
    resumed = load_policy(killed).state_dict()
    assert any(not np.allclose(checkpointed[k], resumed[k]) for k in resumed)  # it trained on from the checkpoint
    assert main(["eval", "--policy", str(killed), "--goals", "uniform:2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[-1])["n_goals"] == 2
