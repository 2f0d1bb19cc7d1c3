"""``build_demos`` on real MCAP session files with the shipped pose model: markers, saving, bad sessions."""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

from watchdemo.cli import main
from watchdemo.core.errors import UserError
from watchdemo.demos.dataset import (
    OBSERVATION_LAYOUT,
    build_demos,
    load_demos,
    summary_table,
)
from watchdemo.pose.run import run_pose
from watchdemo.sim.virtual_session import make_session

T0_NS = 1_700_000_000_000_000_000


def write_session(path, session, *, events=True, metadata=None):
    """Write a virtual session as the recorder would: datagrams at receive times, markers, metadata."""
    return session.write_recording(path, events=events, metadata=metadata, start_ns=T0_NS)


@pytest.fixture(scope="module")
def marked(tmp_path_factory, predictor):
    """A session with start/stop markers built into a demos folder, with its truth."""
    folder = tmp_path_factory.mktemp("marked")
    session = make_session(task="shelf", seed=11)
    session.save_truth(folder / "truth")  # NumPy writes truth.npz, as ``watch --truth truth`` does
    path = write_session(folder / "s.mcap", session)
    # The truth file is accepted by the name it was asked for, without the suffix NumPy added.
    demo_set = build_demos([path], folder / "demos", [folder / "truth"], predictor=predictor, mc_samples=10)
    return session, folder, demo_set


def test_markers_give_the_demos_and_their_goals(marked):
    session, _, demo_set = marked
    assert len(demo_set.demos) == 6
    np.testing.assert_allclose(demo_set.goals, session.goals_world)
    assert all(d["segment_source"] == "events" and d["goal_source"] == "markers" for d in demo_set.demos)
    assert demo_set.summary()["replay_success"] >= 5
    assert all(0 < d["wrist_error_cm"] < 15 for d in demo_set.demos)  # accuracy is the pose stage's; see e2e


def test_the_folder_loads_back_with_imitation_trajectories_of_the_env_horizon(marked):
    _, folder, demo_set = marked
    loaded = load_demos(folder / "demos")
    assert loaded.manifest == json.loads((folder / "demos" / "demos.json").read_text())
    assert len(loaded.trajectories) == 6 and (folder / "demos" / "demos.png").stat().st_size > 10_000
    horizon = loaded.manifest["env"]["horizon"]
    for original, again in zip(demo_set.trajectories, loaded.trajectories):
        assert again.obs.shape == (horizon + 1, len(OBSERVATION_LAYOUT)) and again.acts.shape == (horizon, 4)
        np.testing.assert_array_equal(original.obs, again.obs)
        np.testing.assert_array_equal(original.acts, again.acts)
    # The layout is the env's: the desired goal columns hold the demo's goal.
    first = loaded.trajectories[0].obs[0]
    np.testing.assert_allclose(first[3:6], loaded.demos[0]["goal"], atol=1e-6)
    assert len(loaded.successful()) == loaded.summary()["replay_success"]
    assert "replay" in summary_table(loaded).splitlines()[0]


def _demonstrated_goal(session, rows):
    """Which of the session's goals the person was demonstrating over ``rows`` (truth, by majority)."""
    demo = session.truth["demo"][rows[0] : rows[1]]
    return int(np.bincount(demo[demo >= 0]).argmax())


def test_without_markers_the_motion_gives_the_demos_and_says_why_one_is_left_out(tmp_path, predictor):
    session = make_session(task="shelf", seed=12)
    path = write_session(tmp_path / "s.mcap", session, events=False)
    demo_set = build_demos([path], None, predictor=predictor, mc_samples=0)
    assert all(d["segment_source"] == "motion" and d["goal_source"] == "rest" for d in demo_set.demos)
    # Each demo found is a different one of the six, its goal (where the estimated wrist came to
    # rest) at most 10 cm off the true one; a demo whose rest the pose model puts off the shelf is
    # named in the notes, not silently lost.
    demonstrated = [_demonstrated_goal(session, d["rows"]) for d in demo_set.demos]
    assert len(demo_set.demos) >= 5 and len(set(demonstrated)) == len(demonstrated)
    assert np.linalg.norm(demo_set.goals - session.goals_world[demonstrated], axis=1).max() < 0.10
    missing = 6 - len(demo_set.demos)
    assert sum("without resting on a shelf board" in n for n in demo_set.manifest["notes"]) == missing


def test_missing_calibration_is_estimated_with_a_note_or_refused_clearly(tmp_path, predictor):
    unsent = make_session(task="shelf", seed=13, send_calibration=False, goals_world=[[0.47, 0.0, 0.17]])
    demo_set = build_demos([write_session(tmp_path / "a.mcap", unsent)], None, predictor=predictor, mc_samples=0)
    assert len(demo_set.demos) == 1
    assert any("estimated" in note for note in demo_set.manifest["notes"])
    never = make_session(task="shelf", seed=13, calibrate=False, goals_world=[[0.47, 0.0, 0.17]])
    with pytest.raises(UserError, match="calibrat"):
        build_demos([write_session(tmp_path / "b.mcap", never)], None, predictor=predictor)


def test_a_right_wrist_session_is_refused(tmp_path, predictor):
    session = make_session(task="shelf", seed=14, goals_world=[[0.47, 0.0, 0.17]])
    path = write_session(tmp_path / "s.mcap", session, metadata={"handedness": "right"})
    with pytest.raises(UserError, match="left"):
        build_demos([path], None, predictor=predictor)


def test_a_session_from_the_right_wrist_is_refused_even_when_its_metadata_says_left(tmp_path, predictor):
    session = make_session(task="shelf", seed=14, goals_world=[[0.47, 0.0, 0.17]], wrist="right")
    path = write_session(tmp_path / "s.mcap", session, metadata={"handedness": "left"})
    with pytest.raises(UserError, match="recording shows the watch on the right wrist"):
        build_demos([path], None, predictor=predictor)
    with pytest.raises(UserError, match="right wrist"):
        run_pose(path, tmp_path / "posed.mcap", predictor=predictor, mc_samples=0)


def test_random_motion_yields_no_demos_and_says_so(tmp_path, predictor):
    session = make_session(task="random", seconds=20, seed=15)
    with pytest.raises(UserError, match="no demonstrations"):
        build_demos([write_session(tmp_path / "s.mcap", session)], None, predictor=predictor, mc_samples=0)


def test_cli_errors_are_one_line(tmp_path, capsys):
    assert main(["demos", "build", str(tmp_path / "missing.mcap"), "--out", str(tmp_path / "d")]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("watchdemo demos: error:") and "no such file" in error and "\n" not in error
    assert main(["demos", "build", "a.mcap", "b.mcap", "--truth", "t.npz", "--out", str(tmp_path)]) == 2
    assert "once per session" in capsys.readouterr().err


def test_a_damaged_session_still_gives_its_demos_and_says_what_was_lost(tmp_path, capsys):
    """5 KB zeroed in the middle of a session flushed like the recorder's: one chunk is lost, and said."""
    session = make_session(task="shelf", seed=12)
    path = session.write_recording(tmp_path / "s.mcap", events=False, chunk_every_s=0.5)
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 5000] = bytes(5000)
    path.write_bytes(bytes(data))
    assert main(["demos", "build", str(path), "--out", str(tmp_path / "demos"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["demos"] >= 5 and 0.0 < summary["lost_seconds"] <= 1.5 and summary["lost_messages"] > 0
    manifest = json.loads((tmp_path / "demos" / "demos.json").read_text())
    assert manifest["sessions"][0]["damaged"] and any("damaged: lost" in note for note in manifest["notes"])


class Payload:
    """Encoded by jsonpickle and decoded again, it creates ``marker``: any code could run in its place."""

    def __init__(self, marker) -> None:
        self.marker = marker

    def __reduce__(self):
        return (pathlib.Path.touch, (self.marker,))


def test_a_jsonpickle_payload_in_the_trajectories_never_runs(marked, tmp_path):
    # imitation stores each step's infos as jsonpickle, whose decoding can run code: a crafted folder's
    # infos touch a marker file when imitation's own loader reads them; load_demos never decodes them.
    import shutil

    from imitation.data import serialize
    from imitation.data.types import TrajectoryWithRew

    _, folder, demo_set = marked
    demos, marker = tmp_path / "demos", tmp_path / "marker"
    shutil.copytree(folder / "demos", demos)
    infos = np.array([{"note": Payload(marker)}] * len(demo_set.trajectories[0].acts))
    crafted = [
        TrajectoryWithRew(obs=t.obs, acts=t.acts, infos=infos, terminal=True, rews=t.rews) for t in demo_set.trajectories
    ]
    shutil.rmtree(demos / "trajectories")
    serialize.save(demos / "trajectories", crafted)
    loaded = load_demos(demos)
    assert len(loaded.trajectories) == 6 and all(t.infos is None for t in loaded.trajectories)
    assert not marker.exists()
    serialize.load(demos / "trajectories")[0].infos[0]  # what imitation's loader does with them
    assert marker.exists()
