"""Every kind of file a command reads, garbled or cut short, makes the real CLI say so in one line, exit 2.

The inputs are real: a recorded virtual session, its truth file, the shipped pose model, CSV files
of ``pose export``, a GAIL run of ``train`` (with its checkpoint) and a demos folder of ``demos
build``. Each case damages one file of a fresh copy and runs ``watchdemo.cli.main``: ``garbled``
overwrites the second half with random bytes, ``truncated`` keeps the first half. Sessions are
read up to damage by design (``tests/test_session_recovery.py``), so theirs are ``random`` (no MCAP
left) and ``header only`` (cut before the first datagram).
"""

from __future__ import annotations

import shutil
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from watchdemo.cli import main
from watchdemo.envs.goals import goal_set
from watchdemo.policies.config import TrainConfig
from watchdemo.policies.demos import load_demonstrations
from watchdemo.policies.train import train
from watchdemo.pose.inference import DEFAULT_MODEL
from watchdemo.sim.virtual_session import make_session

TINY = {"n_envs": 2, "n_steps": 40, "batch_size": 40, "timesteps": 80, "checkpoint_every": 80, "warm_start_epochs": 1}


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    """One of each input, made by the commands that make them."""
    root = tmp_path_factory.mktemp("inputs")
    session = make_session(task="shelf", goals_world=goal_set("demo")[:2], seed=3)
    session.write_recording(root / "s.mcap", events=True)
    session.save_truth(root / "truth.npz")
    shutil.copy(resources.files("watchdemo.pose").joinpath(DEFAULT_MODEL), root / "model.pt")
    assert main(["pose", "export", "--out", str(root / "csv"), "--subjects", "2", "--seconds", "3"]) == 0
    assert main(["demos", "build", str(root / "s.mcap"), "--out", str(root / "demos"), "--mc-samples", "0",
                 "--no-plot", "--json"]) == 0
    train(TrainConfig(algo="gail", **TINY), load_demonstrations("scripted"), root / "run")
    return root


def garbled(data: bytes) -> bytes:
    half = len(data) // 2
    return data[:half] + np.random.default_rng(0).bytes(len(data) - half)


#: The placeholders of the commands below, and the input each stands for.
INPUTS = {"session": "s.mcap", "truth": "truth.npz", "model": "model.pt", "csv": "csv", "run": "run", "demos": "demos"}

DAMAGE = {
    "garbled": garbled,
    "truncated": lambda data: data[: len(data) // 2],
    "random": lambda data: np.random.default_rng(1).bytes(len(data)),
    "header only": lambda data: data[:40],
}

SESSION_COMMANDS = {
    "pose run": ["pose", "run", "{session}", "--out", "{tmp}/out.mcap", "--mc-samples", "0", "--quiet"],
    "demos build": ["demos", "build", "{session}", "--out", "{tmp}/d", "--mc-samples", "0", "--no-plot", "--json"],
}
MODEL_COMMANDS = {
    **{name: [*argv, "--model", "{model}"] for name, argv in SESSION_COMMANDS.items()},
    "pose eval": ["pose", "eval", "--model", "{model}", "--subjects", "1", "--seconds", "2"],
}
EVAL = ["eval", "--policy", "{run}", "--goals", "uniform:1"]
RESUME = ["train", "--resume", "--out", "{run}"]

#: (file damaged, relative to the inputs; how; the command; what the one line must say)
CASES = [
    ("s.mcap", "random", ["inspect", "{session}"], "not an MCAP session file"),
    *[("s.mcap", how, argv, "s.mcap") for argv in SESSION_COMMANDS.values() for how in ("random", "header only")],
    *[("truth.npz", how, [*SESSION_COMMANDS["demos build"], "--truth", "{truth}"], "not a virtual-watch truth file")
      for how in ("garbled", "truncated")],
    *[("model.pt", how, argv, "not a usable pose model") for argv in MODEL_COMMANDS.values()
      for how in ("garbled", "truncated")],
    *[(f"csv/{name}", how, argv, "subject") for how in ("garbled", "truncated") for name, argv in (
        ("subject0_recording0.csv", ["pose", "eval", "--data", "csv", "--csv", "{csv}/subject0_recording0.csv"]),
        ("subject1_recording1.csv", ["pose", "train", "--data", "csv", "--csv", "{csv}", "--out", "{tmp}/m.pt"]),
    )],
    *[(f"run/{name}", how, EVAL, name) for name in ("config.json", "policy.json", "policy.pt", "normalizer.json")
      for how in ("garbled", "truncated")],
    *[(f"run/{name}", how, RESUME, name) for how in ("garbled", "truncated") for name in (
        "config.json", "checkpoint/progress.json", "checkpoint/policy.pt", "checkpoint/optimizer.pt",
        "checkpoint/normalizer.json", "checkpoint/discriminator.pt",
    )],
    *[(f"demos/{name}", how, ["train", "--demos", "{demos}", "--out", "{tmp}/run"], "demos") for how in ("garbled", "truncated")
      for name in ("demos.json", "trajectories/data-00000-of-00001.arrow", "trajectories/state.json",
                   "trajectories/dataset_info.json")],
]


@pytest.mark.parametrize(("damaged", "how", "argv", "says"), CASES, ids=[f"{c[2][0]}-{c[0]}-{c[1]}" for c in CASES])
def test_a_damaged_input_is_one_clear_line_and_exit_2(inputs, tmp_path, capsys, damaged, how, argv, says):
    top = damaged.split("/")[0]
    copy = tmp_path / top
    (shutil.copytree if (inputs / top).is_dir() else shutil.copy)(inputs / top, copy)
    target = tmp_path / damaged
    original = target.read_bytes()
    target.write_bytes(DAMAGE[how](original))
    assert target.read_bytes() != original
    places = {key: str((tmp_path if name == top else inputs) / name) for key, name in INPUTS.items()}
    args = [arg.format_map({**places, "tmp": str(tmp_path)}) for arg in argv]
    status = main(args)
    err = capsys.readouterr().err.strip()
    assert status == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert err.startswith(f"watchdemo {args[0]}: error: ") and says in err, err
