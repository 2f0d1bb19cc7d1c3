"""Demos and evaluation rollouts as Minari and LeRobot datasets, read back with each format's own reader.

The demos are built by the real pipeline (virtual watch session -> pose model -> retarget -> replay);
Minari reads its dataset back with ``minari.load_dataset``; the LeRobot layout is read with
``datasets.load_dataset("parquet")`` as ``LeRobotDataset`` does (the ``lerobot`` package itself
cannot be installed beside our pins).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_policies_cli import one_line_error

from watchdemo.cli import main
from watchdemo.demos.dataset import build_demos, load_demos
from watchdemo.envs.observation import flat_names, split_flat
from watchdemo.policies.layout import ACHIEVED, DESIRED
from watchdemo.sim.virtual_session import make_session

T0_NS = 1_700_000_000_000_000_000


@pytest.fixture(scope="module")
def demos_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("demos")
    session = make_session(task="shelf", seed=3)
    path = session.write_recording(folder / "s.mcap", events=True, start_ns=T0_NS)
    build_demos([path], folder / "demos", mc_samples=4, plot=False)
    return folder / "demos"


def read_parquet(folder, tmp_path):
    import datasets

    datasets.disable_progress_bars()
    return datasets.load_dataset("parquet", data_files=str(folder / "data" / "*" / "*.parquet"), split="train",
                                 cache_dir=str(tmp_path / "hf-cache"))


def test_demos_export_minari_reads_back_with_minari_as_the_same_numbers(demos_folder, tmp_path, monkeypatch, capsys):
    import minari

    assert main(["demos", "export", str(demos_folder), "--format", "minari", "--out", str(tmp_path)]) == 0
    demo_set = load_demos(demos_folder)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    dataset = minari.load_dataset("watchdemo/shelf-place/demos-v0")
    assert dataset.total_episodes == len(demo_set.trajectories) and dataset.total_steps == 40 * len(demo_set.trajectories)
    for episode, trajectory, record in zip(dataset.iterate_episodes(), demo_set.trajectories, demo_set.demos):
        for key, part in split_flat(trajectory.obs).items():
            np.testing.assert_array_equal(episode.observations[key], part)
        np.testing.assert_array_equal(episode.actions, trajectory.acts)
        # The env's dense reward: minus the cube's distance to the goal after each step.
        distance = np.linalg.norm(trajectory.obs[1:, ACHIEVED] - trajectory.obs[1:, DESIRED], axis=1)
        np.testing.assert_allclose(episode.rewards, -distance, rtol=1e-6)
        np.testing.assert_allclose(episode.rewards, trajectory.rews, atol=1e-6)  # what the replay recorded
        assert bool(episode.infos["success"][-1, 0]) == record["replay_success"]
        assert episode.truncations[-1] and not episode.terminations.any()
    env = dataset.recover_environment()
    obs, _ = env.reset(seed=0)
    assert dataset.observation_space.contains(obs)
    env.close()
    assert "already exists" in one_line_error(
        capsys, ["demos", "export", str(demos_folder), "--format", "minari", "--out", str(tmp_path)])


def test_demos_export_lerobot_reads_back_with_datasets_as_the_same_numbers(demos_folder, tmp_path, capsys):
    out = tmp_path / "lerobot"
    assert main(["demos", "export", str(demos_folder), "--format", "lerobot", "--out", str(out)]) == 0
    demo_set = load_demos(demos_folder)
    frames = read_parquet(out, tmp_path).with_format("numpy")
    count = len(demo_set.trajectories)
    assert len(frames) == 40 * count
    for index, trajectory in enumerate(demo_set.trajectories):
        mine = frames.filter(lambda row, i=index: row["episode_index"] == i)
        column = {key: np.asarray(mine[key]) for key in mine.column_names}
        np.testing.assert_array_equal(np.stack(column["observation.state"]), trajectory.obs[:-1])
        np.testing.assert_array_equal(np.stack(column["action"]), trajectory.acts)
        np.testing.assert_allclose(column["next.reward"], trajectory.rews, atol=1e-6)
        assert column["frame_index"].tolist() == list(range(40)) and column["next.done"].tolist() == [False] * 39 + [True]
        assert column["index"].tolist() == list(range(40 * index, 40 * index + 40))
        np.testing.assert_allclose(column["timestamp"], np.arange(40) / 10, atol=1e-6)
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v2.1" and info["fps"] == pytest.approx(10.0)
    assert info["total_episodes"] == count and info["total_frames"] == 40 * count
    assert info["features"]["observation.state"]["names"] == list(flat_names())
    episodes = [json.loads(line) for line in (out / "meta" / "episodes.jsonl").read_text().splitlines()]
    assert [e["length"] for e in episodes] == [40] * count
    stats = json.loads((out / "meta" / "episodes_stats.jsonl").read_text().splitlines()[0])["stats"]
    np.testing.assert_allclose(stats["action"]["mean"], demo_set.trajectories[0].acts.mean(axis=0), rtol=1e-5)
    assert "already holds" in one_line_error(
        capsys, ["demos", "export", str(demos_folder), "--format", "lerobot", "--out", str(out)])


def test_eval_exports_its_rollouts_in_both_formats(tmp_path, monkeypatch):
    import csv

    import minari

    from watchdemo.policies.config import TrainConfig
    from watchdemo.policies.train import train

    train(TrainConfig(algo="scripted"), None, tmp_path / "run")
    out = tmp_path / "eval"
    assert main(["eval", "--policy", str(tmp_path / "run"), "--goals", "between", "--out", str(out),
                 "--export", "minari", "--export", "lerobot"]) == 0
    with open(out / "trajectories.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    last = [np.array([float(r[f"cube_{a}"]) for a in "xyz"]) for r in rows if r["step"] == "40"]
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(out / "minari"))
    dataset = minari.load_dataset("watchdemo/shelf-place/eval-v0")
    assert dataset.total_episodes == 4
    for episode, cube in zip(dataset.iterate_episodes(), last):
        np.testing.assert_allclose(episode.observations["achieved_goal"][-1], cube, atol=1e-6)
        assert episode.infos["success"][-1, 0]  # the expert places every between goal
    frames = read_parquet(out / "lerobot", tmp_path)
    assert len(frames) == 4 * 40 and sum(frames["next.success"]) == 4
