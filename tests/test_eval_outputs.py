"""``watchdemo eval`` on goals the user chooses, and the episodes it writes: CSV, Foxglove MCAP, videos.

Everything runs the real scripted expert in the real MuJoCo env; the files are read back with the
csv module and the MCAP reader, the SceneUpdates decoded with Foxglove's own protobuf classes.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json

import numpy as np
import pytest
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from test_policies_cli import one_line_error

from watchdemo.cli import main
from watchdemo.envs.goals import BOARD_TOPS, START_POSITION
from watchdemo.policies import rollouts
from watchdemo.policies.config import TrainConfig
from watchdemo.policies.train import train
from watchdemo.record.session_io import iter_messages, read_session

HORIZON = 40


@pytest.fixture(scope="module")
def scripted_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "scripted"
    train(TrainConfig(algo="scripted"), None, run)
    return run


@pytest.fixture(scope="module")
def written(scripted_run, tmp_path_factory):
    """An eval of a goal file plus two --goal points, written with --out; returns (folder, JSON summary)."""
    folder = tmp_path_factory.mktemp("eval")
    goals = folder / "goals.csv"
    goals.write_text("x,y,z\n0.47,-0.075,0.17\n0.45,0.12,0.42\n")
    argv = ["eval", "--policy", str(scripted_run), "--goals", str(goals), "--goal", "0.49,0.05,0.17",
            "--goal", "0.47,-0.15,0.42", "--demos", "scripted", "--out", str(folder / "out"), "--json"]
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        assert main(argv) == 0
    return folder / "out", json.loads(stdout.getvalue().strip().splitlines()[-1])


def test_eval_takes_a_goal_file_and_given_goals_and_names_them(written):
    _, summary = written
    assert summary["n_goals"] == 4 and summary["goals"].endswith("goals.csv+2 given goals")
    assert summary["success_rate"] == 1.0  # the via-point expert places all four


def test_a_goal_off_the_boards_is_refused_in_one_line(scripted_run, capsys):
    error = one_line_error(capsys, ["eval", "--policy", str(scripted_run), "--goal", "0.47,0,0.30"])
    assert "0.47,0,0.3 (--goal 0.47,0,0.30) is not on a reachable board" in error and "z 0.17 or 0.42" in error
    assert "three comma-separated" in one_line_error(capsys, ["eval", "--policy", str(scripted_run), "--goal", "0.47,0"])
    assert "give --out DIR" in one_line_error(capsys, ["eval", "--policy", str(scripted_run), "--goals", "between", "--videos"])


def test_the_csv_has_a_row_per_goal_and_step_that_agrees_with_the_summary(written):
    folder, summary = written
    with open(folder / rollouts.TRAJECTORIES_CSV, newline="") as file:
        rows = list(csv.DictReader(file))
    assert list(rows[0])[0] == "goal_index" and list(rows[0])[1:] == list(rollouts.CSV_COLUMNS)
    assert len(rows) == 4 * (HORIZON + 1)
    episodes = json.loads((folder / rollouts.SUMMARY_JSON).read_text())["episodes"]
    for index, episode in enumerate(episodes):
        mine = [r for r in rows if int(r["goal_index"]) == index]
        assert [int(r["step"]) for r in mine] == list(range(HORIZON + 1))
        tool = np.array([[float(r[f"tool_{a}"]) for a in "xyz"] for r in mine])
        cube = np.array([[float(r[f"cube_{a}"]) for a in "xyz"] for r in mine])
        np.testing.assert_allclose(tool[0], START_POSITION, atol=1e-3)
        np.testing.assert_allclose(cube[-1], episode["goal"], atol=0.02)  # it was placed
        assert np.linalg.norm(cube[-1] - episode["goal"]) == pytest.approx(episode["placement_error_m"], abs=1e-5)
        released = [int(r["released"]) for r in mine]
        assert released.index(1) == episode["release_step"] + 1  # let go by the action of that step
        assert {int(r["release_step"]) for r in mine} == {episode["release_step"]}
        assert all(r["success"] == "1" and r["collision"] == "0" for r in mine)
        assert mine[-1]["action_vx"] == "" and mine[0]["action_release"] == "-1.000000"
    assert summary["placement_error_cm_median"] == pytest.approx(
        100 * np.median([e["placement_error_m"] for e in episodes]))


def test_the_mcap_holds_a_foxglove_scene_per_step_that_matches_the_csv(written):
    folder, _ = written
    path = folder / rollouts.TRAJECTORIES_MCAP
    session = read_session(path)
    assert session.complete and session.metadata["kind"] == "watchdemo evaluation" and session.metadata["n_goals"] == 4
    scenes = list(iter_messages(path, [rollouts.TOPIC_SCENE]))
    assert len(scenes) == 4 * (HORIZON + 1)
    assert scenes[0].schema.name == "foxglove.SceneUpdate" and scenes[0].encoding == "protobuf"
    times = [m.log_time_ns for m in scenes]
    assert times == sorted(times) and times[1] - times[0] == 100_000_000  # 10 Hz
    with open(folder / rollouts.TRAJECTORIES_CSV, newline="") as file:
        rows = list(csv.DictReader(file))
    for index in range(4):
        last = SceneUpdate.FromString(scenes[index * (HORIZON + 1) + HORIZON].data)
        entities = {e.id: e for e in last.entities}
        assert set(entities) == {"shelf", "goal", "cube", "tool", "label"}
        row = rows[index * (HORIZON + 1) + HORIZON]
        cube = entities["cube"].cubes[0].pose.position
        assert [cube.x, cube.y, cube.z] == pytest.approx([float(row[f"cube_{a}"]) for a in "xyz"], abs=1e-5)
        assert len(entities["tool"].lines[0].points) == HORIZON + 1  # the whole path by the last step
        assert f"goal {index + 1}/4" in entities["label"].texts[0].text
    shelf = SceneUpdate.FromString(scenes[0].data).entities[0]
    tops = sorted(round(c.pose.position.z + c.size.z / 2, 4) for c in shelf.cubes)
    assert len(shelf.cubes) == 11 and all(top in tops for top in BOARD_TOPS)  # the model's boxes
    outcomes = [json.loads(m.data) for m in iter_messages(path, [rollouts.TOPIC_EPISODES])]
    assert [o["goal_index"] for o in outcomes] == [0, 1, 2, 3] and all(o["success"] for o in outcomes)


def test_dtw_demos_is_near_zero_against_the_demos_the_policy_reproduces(written, scripted_run):
    from watchdemo.policies.evaluate import evaluate

    _, summary = written
    # The scripted expert against its own demos, on their goals: the same paths, a few mm at most.
    own = evaluate(scripted_run, "demo", demos="scripted").summary()
    other = evaluate(scripted_run, "demo", demos="virtual").summary()
    assert own["dtw_demos"] < 0.3 < 2.0 < other["dtw_demos"]
    # The virtual person's path is the truth only for its own demos.
    assert own["dtw_virtual"] is None and other["dtw_virtual"] == pytest.approx(other["dtw"])
    assert summary["demos"] == "scripted" and summary["dtw_demos"] < summary["dtw"]


def test_videos_writes_one_gif_per_goal(scripted_run, tmp_path, capsys):
    from PIL import Image

    assert main(["eval", "--policy", str(scripted_run), "--goal", "0.47,0,0.17", "--goal", "0.47,0.1,0.42",
                 "--out", str(tmp_path), "--videos"]) == 0
    gifs = sorted((tmp_path / "videos").glob("*.gif"))
    assert [g.name for g in gifs] == ["goal_000.gif", "goal_001.gif"]
    with Image.open(gifs[1]) as gif:
        assert gif.n_frames > 10 and gif.size == (320, 240)
