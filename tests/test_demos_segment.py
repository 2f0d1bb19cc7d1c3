"""Segmentation of virtual sessions: demos from the motion (rests) and from markers, against the truth."""

from __future__ import annotations

import datetime

import numpy as np
import pytest

from watchdemo.demos import segment
from watchdemo.envs.goals import goal_set
from watchdemo.record import protocol
from watchdemo.sim.virtual_session import PHASES, make_session


@pytest.fixture(scope="module")
def shelf_session():
    return make_session(task="shelf", seed=3)


def _motion_segments(session, wrist=None, fields=None):
    fields = session.fields if fields is None else fields
    times = protocol.watch_time_s(fields)
    wrist = session.truth["wrist"] if wrist is None else wrist
    rests = segment.find_rests(fields, times, lambda rows: wrist[rows], session.placement)
    return segment.check_segments(segment.segment_by_motion(rests, times), times), times


def test_motion_finds_each_demo_from_onset_to_rest_at_the_goal(shelf_session):
    found, times = _motion_segments(shelf_session)
    truth = shelf_session.truth
    assert len(found.segments) == 6, found.notes
    for number, seg in enumerate(found.segments):
        demo_rows = np.flatnonzero(truth["demo"] == number)
        moving = demo_rows[truth["phase"][demo_rows] == PHASES["demo"]]
        inside = truth["demo"][seg.start : seg.stop]
        assert set(inside[inside >= 0]) == {number}  # one demo per segment, in order
        # Starts at rest just before the onset, ends once the wrist rests at the goal.
        assert np.linalg.norm(truth["wrist"][seg.start] - truth["wrist"][moving[0]]) < 0.005
        assert times[moving[0]] - times[seg.start] < 0.35
        at_rest = truth["wrist"][moving[-1]]
        assert np.linalg.norm(truth["wrist"][seg.stop - 1] - at_rest) < 0.005
        assert times[seg.stop - 1] - times[moving[-1]] < 0.3
        assert seg.source == "motion" and seg.goal_source == "rest"
        assert np.linalg.norm(seg.goal - shelf_session.goals_world[number]) < 0.01


def test_motion_segmentation_tolerates_a_biased_pose_estimate(shelf_session):
    biased = shelf_session.truth["wrist"] + np.array([0.04, -0.03, 0.05])
    found, _ = _motion_segments(shelf_session, biased)
    assert len(found.segments) == 6


def test_random_motion_has_no_demos():
    session = make_session(task="random", seconds=30, seed=1)
    found, _ = _motion_segments(session)
    assert found.segments == []


@pytest.mark.parametrize("app_version", ["current", "older"])
def test_calibration_holds_are_not_demos(app_version):
    session = make_session(task="shelf", goals_world=goal_set("demo")[:2], seed=8, app_version=app_version)
    found, _ = _motion_segments(session)
    calibration = np.isin(session.truth["phase"], [PHASES[name] for name in ("calib_chest", "calib_forward", "calib_level")])
    last_calibration_row = np.flatnonzero(calibration)[-1]
    assert len(found.segments) == 2 and all(seg.start > last_calibration_row for seg in found.segments)


def test_a_long_gap_inside_a_demo_drops_it_with_a_note_and_a_short_one_is_kept(shelf_session):
    truth = shelf_session.truth
    rows = np.arange(len(shelf_session.fields))
    times = protocol.watch_time_s(shelf_session.fields)
    demo0 = np.flatnonzero(truth["demo"] == 0)
    demo1 = np.flatnonzero(truth["demo"] == 1)
    middle0, middle1 = times[demo0[len(demo0) // 2]], times[demo1[len(demo1) // 2]]
    lost = ((times > middle0) & (times < middle0 + 0.5)) | ((times > middle1) & (times < middle1 + 0.1))
    keep = rows[~lost]
    found, _ = _motion_segments(shelf_session, truth["wrist"][keep], shelf_session.fields[keep])
    assert len(found.segments) == 5
    assert any("gap" in note and "skipped" in note for note in found.notes)


def test_markers_cut_demos_and_discard_drops_the_last_one():
    events = [
        {"kind": "start", "goal": [0.47, 0.0, 0.17]},
        {"kind": "stop"},
        {"kind": "start", "goal": None},
        {"kind": "stop"},
        {"kind": "discard"},
        {"kind": "start", "goal": [0.47, 0.15, 0.42]},
        {"kind": "stop", "goal": [0.47, 0.15, 0.42]},
        {"kind": "stop"},
    ]
    found = segment.segment_by_events(events, np.array([10, 200, 300, 500, 510, 600, 900, 950]), 1000)
    assert [(s.start, s.stop) for s in found.segments] == [(10, 201), (600, 901)]
    np.testing.assert_allclose(found.segments[0].goal, [0.47, 0.0, 0.17])
    assert any("discarded" in n for n in found.notes) and any("no 'start'" in n for n in found.notes)


def test_too_short_demos_are_skipped_with_a_note():
    times = np.arange(0, 10, 0.01)
    short = segment.Segmentation([segment.Segment(100, 130, None, "events"), segment.Segment(200, 400, None, "events")], [])
    checked = segment.check_segments(short, times)
    assert [(s.start, s.stop) for s in checked.segments] == [(200, 400)]
    assert "only 0.29 s" in checked.notes[0]


def test_watch_time_runs_on_across_midnight_and_time_order_fixes_reordering():
    session = make_session(task="random", seconds=20, seed=2, start_clock=datetime.datetime(2024, 5, 1, 23, 59, 50))
    times = protocol.watch_time_s(session.fields)
    np.testing.assert_allclose(np.diff(times), np.diff(session.send_time_s), atol=2e-6)
    rng = np.random.default_rng(0)
    shuffled = np.concatenate([rng.permutation(len(times)), [5, 6, 7]])  # reordered, three repeated
    order = protocol.time_order(session.fields[shuffled])
    np.testing.assert_array_equal(shuffled[order], np.arange(len(times)))
