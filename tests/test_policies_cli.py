"""User errors of train and eval are one clear line on stderr and exit status 2, never a traceback."""

from __future__ import annotations

import pytest

from watchdemo.cli import main
from watchdemo.policies.config import TrainConfig
from watchdemo.policies.train import train


def one_line_error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


def test_train_errors(tmp_path, capsys):
    assert "give --demos" in one_line_error(capsys, ["train", "--algo", "gail", "--out", str(tmp_path / "a")])
    assert "no demos at" in one_line_error(capsys, ["train", "--demos", str(tmp_path / "nope"), "--out", str(tmp_path / "b")])
    assert "unknown goal set" in one_line_error(
        capsys, ["train", "--demos", "scripted", "--train-goals", "shelf", "--out", str(tmp_path / "c")]
    )
    assert "less than one update" in one_line_error(
        capsys, ["train", "--demos", "scripted", "--timesteps", "10", "--out", str(tmp_path / "d")]
    )
    assert "not a training run" in one_line_error(capsys, ["train", "--resume", "--out", str(tmp_path / "e")])
    train(TrainConfig(algo="scripted"), None, tmp_path / "s")
    assert "already a training run" in one_line_error(capsys, ["train", "--algo", "scripted", "--out", str(tmp_path / "s")])
    assert "gail and ppo" in one_line_error(capsys, ["train", "--resume", "--out", str(tmp_path / "s")])


def test_eval_errors(tmp_path, capsys):
    assert "not a training run" in one_line_error(capsys, ["eval", "--policy", str(tmp_path)])
    train(TrainConfig(algo="scripted"), None, tmp_path / "s")
    assert "unknown goal set" in one_line_error(capsys, ["eval", "--policy", str(tmp_path / "s"), "--goals", "all"])
    assert "only GIF" in one_line_error(capsys, ["eval", "--policy", str(tmp_path / "s"), "--goals", "between",
                                                 "--video", str(tmp_path / "v.mp4")])


@pytest.mark.parametrize("command", ["train", "eval", "compare", "convert", "quickstart"])
def test_help_describes_every_subcommand(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([command, "--help"])
    assert exit_info.value.code == 0
    assert len(capsys.readouterr().out) > 400
