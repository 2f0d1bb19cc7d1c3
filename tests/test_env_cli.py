"""``watchdemo env show`` and ``watchdemo env baselines`` through the real command line."""

from __future__ import annotations

import json
import subprocess
import sys

import matplotlib.image
import pytest

from watchdemo.cli import main


def test_show_renders_a_png_with_a_controller_run(tmp_path, capsys):
    out = tmp_path / "shot.png"
    status = main(["env", "show", "--goal", "0.47,0.15,0.17", "--run", "viapoint", "--out", str(out),
                   "--width", "200", "--height", "150", "--camera", "left"])
    assert status == 0
    printed = capsys.readouterr().out
    assert "viapoint: success=True collision=False" in printed and f"wrote {out}" in printed
    image = matplotlib.image.imread(out)
    assert image.shape[:2] == (150, 200) and image.std() > 0.05


def test_baselines_json_is_the_last_line(capsys):
    assert main(["env", "baselines", "--goals", "demo", "--seed", "1", "--json"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(result) == {"straight", "viapoint"}
    assert result["viapoint"]["success_rate"] == 1.0 and result["viapoint"]["collision_rate"] == 0.0
    assert result["straight"]["success_rate"] == 0.0 and result["straight"]["episodes"] == 6


def test_baselines_table_without_json(capsys):
    assert main(["env", "baselines", "--goals", "between"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:2] == ["controller", "success"]
    assert lines[2].split()[:2] == ["viapoint", "100%"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["env", "show", "--goal", "0.4,0.1"], "three comma-separated numbers"),
        (["env", "show", "--width", "5000"], "image size"),
        (["env", "show", "--out", "/no/such/folder/x.png"], "does not exist"),
        (["env", "baselines", "--goals", "uniform:zero"], "uniform:N"),
        (["env", "baselines", "--goals", "everywhere"], "unknown goal set"),
    ],
)
def test_user_errors_are_one_line_and_exit_2(argv, message):
    run = subprocess.run([sys.executable, "-m", "watchdemo.cli", *argv], capture_output=True, text=True)
    assert run.returncode == 2
    assert message in run.stderr and len(run.stderr.strip().splitlines()) == 1
    assert "Traceback" not in run.stderr


def test_help_describes_both_commands(capsys):
    with pytest.raises(SystemExit):
        main(["env", "--help"])
    text = capsys.readouterr().out
    assert "show" in text and "baselines" in text
