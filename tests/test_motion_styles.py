"""The motion styles beside reaching: recorded postures (the authors' statistics, read right and
matched) and rhythmic bouts."""

from __future__ import annotations

import json

import numpy as np
import pytest

from watchdemo.pose.synthetic import SyntheticSpec, subject_seeds, synthetic_dataset
from watchdemo.record.protocol import GYRO
from watchdemo.sim.postures import COLLECTIONS, MATCHED, STATISTICS_FILE, fit_posture_prior, recorded_numbers
from watchdemo.sim.virtual_human import inside_body
from watchdemo.sim.virtual_session import make_session


def upper_arm_elevation_deg(elbow: np.ndarray) -> np.ndarray:
    return np.degrees(np.arcsin(elbow[:, 2] / np.linalg.norm(elbow, axis=1)))


def test_the_statistics_file_is_the_authors_both_collections():
    collections = json.loads(STATISTICS_FILE.read_text())["collections"]
    assert sorted(collections) == sorted(COLLECTIONS)
    for stats in collections.values():
        assert stats["y_targets"][0] == "gt_larm_6drr_cal_1" and stats["y_targets"][6] == "gt_uarm_6drr_cal_1"
        assert len(stats["yy_m"]) == len(stats["yy_s"]) == 12


def test_collection_b_upper_arm_is_posed_as_its_readme_says():
    """The reference README reads collection B's upper arm as about 20 deg below horizontal and
    40 deg out to the side (their frame: X right, Y up, Z forward; the bone along -X)."""
    mean, _ = recorded_numbers("B")
    x, y, z = -mean[[MATCHED.index(f"gt_uarm_6drr_cal_{i}") for i in (1, 3, 5)]]
    assert np.degrees(np.arctan2(y, np.hypot(x, z))) == pytest.approx(-20.0, abs=2.0)
    assert np.degrees(np.arctan2(-x, z)) == pytest.approx(40.0, abs=2.0)
    with pytest.raises(ValueError, match="unknown collection"):
        recorded_numbers("C")


@pytest.mark.parametrize("collection", COLLECTIONS)
def test_the_prior_has_the_recorded_statistics_over_thousands_of_postures(collection):
    prior = fit_posture_prior(collection)
    (mean, std), (want_mean, want_std) = prior.statistics(), recorded_numbers(collection)
    np.testing.assert_allclose(mean, want_mean, atol=2e-3)
    np.testing.assert_allclose(std, want_std, atol=2e-3)
    assert prior.effective_size() > 1000  # not a handful of postures carrying all the weight


def test_recorded_style_raises_the_arm_and_keeps_it_out_of_the_body():
    reaching = make_session(task="random", seconds=60, seed=4)
    recorded = make_session(task="random", seconds=60, seed=4, style="recorded")
    moving = lambda s: s.truth["phase"] == 7  # noqa: E731
    low = upper_arm_elevation_deg(reaching.truth["elbow"][moving(reaching)]).mean()
    high = upper_arm_elevation_deg(recorded.truth["elbow"][moving(recorded)]).mean()
    assert high > low + 15.0
    # Moves through the body are drawn again (without that check this session's hand passes
    # through the torso for 14 datagrams).
    assert not inside_body(recorded.truth["wrist"]).any()
    # The same subject either way: the style changes only how the person moves.
    assert recorded.subject.upper_arm_m == reaching.subject.upper_arm_m
    assert recorded.subject.heading_rad == reaching.subject.heading_rad
    with pytest.raises(ValueError, match="style must be one of"):
        make_session(task="random", seconds=5, seed=4, style="dancing")


def test_a_recorded_session_says_whose_postures_it_has_and_moves_at_their_pace():
    """Each ``recorded`` session takes one collection; B's people moved more calmly than A's, and
    so do the virtual people that take B (gyro spread; ``MOVE_TIME_SCALE``)."""
    sessions = [make_session(task="random", seconds=30, seed=seed, style="recorded") for seed in range(12)]
    by_collection = {c: [s for s in sessions if s.collection == c] for c in COLLECTIONS}
    assert all(by_collection.values()), {c: len(v) for c, v in by_collection.items()}
    gyro = {c: np.mean([s.fields[:, GYRO].std() for s in group]) for c, group in by_collection.items()}
    assert gyro["B"] < 0.9 * gyro["A"], gyro
    assert make_session(task="random", seconds=5, seed=0).collection is None


def test_a_mixture_splits_the_subjects_between_the_styles():
    spec = SyntheticSpec(random_seconds=20, shelf_goals=0, styles=("reaching", "recorded"))
    seeds = subject_seeds("eval", 4, seed=3)
    assert [spec.style(int(s)) for s in seeds] == ["reaching", "recorded"] * 2
    data = synthetic_dataset(seeds, spec, progress=False)
    elbow, _ = data.positions()
    per_subject = {int(s): upper_arm_elevation_deg(elbow[data.scored & (data.subject == s)]).mean() for s in seeds}
    reaching = [per_subject[int(s)] for s in seeds if spec.style(int(s)) == "reaching"]
    recorded = [per_subject[int(s)] for s in seeds if spec.style(int(s)) == "recorded"]
    assert min(recorded) > max(reaching)


def test_watch_streams_the_recorded_style_and_refuses_an_unknown_one(free_udp_port, tmp_path):
    from watchdemo.cli import main

    truth = tmp_path / "truth.npz"
    args = ["watch", "--quiet", "--to", f"127.0.0.1:{free_udp_port}", "--seconds", "2", "--speed", "20", "--seed", "4"]
    assert main([*args, "--style", "recorded", "--truth", str(truth)]) == 0
    streamed = np.load(truth)["elbow"]
    same = make_session(task="random", seconds=2, seed=4, style="recorded").truth["elbow"]
    np.testing.assert_allclose(streamed, same)
    reaching = make_session(task="random", seconds=2, seed=4).truth["elbow"]
    assert reaching.shape != streamed.shape or not np.allclose(reaching, streamed)
    assert main([*args, "--style", "dancing"]) == 2


def gyro_band_share(session, low_hz: float, high_hz: float) -> float:
    """The share of the watch's turning (gyro power over 0.05 Hz up to ``high_hz``) above ``low_hz``."""
    moving = session.truth["phase"] == 7
    gyro = session.fields[moving][:, 10:13].astype(float)
    t = session.send_time_s[moving]
    power = np.abs(np.fft.rfft(gyro - gyro.mean(0), axis=0)) ** 2
    frequency = np.fft.rfftfreq(len(gyro), (t[-1] - t[0]) / (len(t) - 1))
    band = (frequency > 0.05) & (frequency <= high_hz)
    return float(power[band & (frequency >= low_hz)].sum() / power[band].sum())


def test_rhythmic_style_swings_the_watch_at_the_rhythms_pace():
    from watchdemo.sim.rhythms import RHYTHMS

    low = min(r.frequency_hz[0] for r in RHYTHMS.values())
    high = max(r.frequency_hz[1] for r in RHYTHMS.values())
    rhythmic = make_session(task="random", seconds=60, seed=6, style="rhythmic")
    reaching = make_session(task="random", seconds=60, seed=6)
    # Rhythms put most of the watch's turning into their band; the reaching style's moves do not
    # (measured: 0.91 against 0.41).
    assert gyro_band_share(rhythmic, low, high) > 0.8 > 0.6 > gyro_band_share(reaching, low, high)
    assert not inside_body(rhythmic.truth["wrist"]).any()


def test_a_rhythm_that_would_swing_the_hand_through_the_body_does_not_fit():
    from watchdemo.sim.rhythms import _fits

    across_the_chest = np.radians([-30.0, -60.0, 0.0, 120.0, 0.0])  # the hand 12 cm in front of the chest
    lengths = (0.30, 0.25)
    assert _fits(across_the_chest, np.radians([2.0, 2.0, 0.0, 2.0, 0.0]), lengths)
    assert not _fits(across_the_chest, np.radians([0.0, 0.0, 0.0, 30.0, 0.0]), lengths)  # into the chest
    assert not _fits(across_the_chest, np.radians([45.0, 0.0, 0.0, 0.0, 0.0]), lengths)  # past the azimuth limit


def test_uniform_style_ranges_over_the_joints_without_a_posture_rule():
    """The ``uniform`` style draws every joint on its own within its limits: its upper arm goes from
    hanging to overhead (elevation spread three times the reaching style's; measured 48 against 15
    degrees) and its hand stays out of the body (checking only each move's ends, this session's hand
    is in the body for 82 datagrams)."""
    uniform = make_session(task="random", seconds=60, seed=3, style="uniform")
    reaching = make_session(task="random", seconds=60, seed=3)
    moving = lambda s: s.truth["phase"] == 7  # noqa: E731
    spread = lambda s: upper_arm_elevation_deg(s.truth["elbow"][moving(s)]).std()  # noqa: E731
    assert spread(uniform) > 2.5 * spread(reaching)
    assert not inside_body(uniform.truth["wrist"]).any()
