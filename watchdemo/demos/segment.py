"""Find the demonstrations in a recorded session: from its ``/demo/events`` markers or its motion.

A demonstration runs from the onset of motion out of a rest at the start position until the wrist
comes to rest at a goal on the shelf. Sessions with ``start``/``stop`` markers are cut at the
markers (a ``discard`` drops the demo it follows). Without markers the motion itself is read: the
person holds still between placements, so the session is split into *still holds* (low angular
speed and linear acceleration over a short window) and the movements between them. The holds in
the posture that recurs most often are the rests at the start position (told apart by the
forearm's direction, which the watch measures directly, so a pose estimate's error cannot blur
them); a demo is an excursion from there, ending at its first hold on a shelf board. The calibration holds, mid-way pauses and idle time are not demos.

All times are the watch's own clock (fields ``hour``..``nano``), which survives network loss and
a recorder on a busy host; :func:`watchdemo.record.protocol.watch_time_s` turns them into seconds.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Sequence

import numpy as np

from watchdemo.core.placement import Placement
from watchdemo.core.rotations import quat_normalize, quat_to_matrix
from watchdemo.demos.retarget import snap_goal
from watchdemo.pose.holds import Stillness, still_holds
from watchdemo.record.protocol import ROTVEC

#: A rest: angular speed and linear acceleration, averaged over 0.2 s, below 0.25 rad/s and
#: 0.6 m/s^2 for at least 0.25 s (people hold a placed cube for about half a second).
REST = Stillness(window_s=0.2, gyro_max=0.25, lacc_max=0.6, min_hold_s=0.25)
#: Rests at the start last at least this long (people settle before each placement).
START_REST_S = 0.8
#: Holds whose forearm directions lie within this angle of each other are in the same posture.
SAME_POSTURE_DEG = 25.0
#: A demo is extended this far into the holds around it, so it starts and ends at rest.
MARGIN_S = 0.1
#: Demos shorter than this are rejected as accidental twitches ...
MIN_DEMO_S = 0.5
#: ... and longer ones as something other than one placement.
MAX_DEMO_S = 10.0
#: Watch-clock gaps up to this long are interpolated over; longer ones split the session.
MAX_GAP_S = 0.25


@dataclasses.dataclass(frozen=True)
class Segment:
    """One demonstration's rows in a session.

    Attributes:
        start, stop: the row range ``[start, stop)`` in the session's (time-ordered) rows.
        goal: the goal in the env world frame: from the markers, or the rest at the end snapped
            onto its board; None when the markers name none (retargeting finds it then).
        source: ``"events"`` or ``"motion"``: how the segment was found.
    """

    start: int
    stop: int
    goal: np.ndarray | None
    source: str

    @property
    def goal_source(self) -> str:
        """Where the goal came from: ``"markers"`` or ``"rest"``."""
        return "markers" if self.source == "events" and self.goal is not None else "rest"


@dataclasses.dataclass
class Rests:
    """The still holds of a session and where the wrist was in each (env world frame).

    Attributes:
        holds: row ranges ``[start, stop)`` of the holds, in time order.
        positions: ``(K, 3)`` the wrist's mean position in each hold.
        at_start: ``(K,)`` bool, the rests at the start position: holds of at least
            :data:`START_REST_S` in the posture the person comes back to most often.
    """

    holds: list[tuple[int, int]]
    positions: np.ndarray
    at_start: np.ndarray

    @property
    def start_position(self) -> np.ndarray | None:
        """Median wrist position of the rests at the start, or None with fewer than two of them."""
        return np.median(self.positions[self.at_start], axis=0) if self.at_start.sum() >= 2 else None


@dataclasses.dataclass
class Segmentation:
    """The demos found in a session and what was left out, with the reason for each."""

    segments: list[Segment]
    notes: list[str]


def gaps(times_s: np.ndarray, max_gap_s: float = MAX_GAP_S) -> np.ndarray:
    """Rows that follow a watch-clock gap longer than ``max_gap_s`` (lost datagrams)."""
    return np.flatnonzero(np.diff(times_s) > max_gap_s) + 1


def segment_by_events(
    events: Sequence[dict[str, Any]], event_rows: np.ndarray, n_rows: int
) -> Segmentation:
    """Demos between ``start`` and ``stop`` markers; a ``discard`` drops the demo just before it.

    Args:
        events: markers in time order, dicts with ``kind`` and optionally ``goal``.
        event_rows: the session row at which each marker happened.
        n_rows: rows in the session.
    """
    segments: list[Segment] = []
    notes: list[str] = []
    open_start: int | None = None
    open_goal = None
    for event, row in zip(events, event_rows):
        kind = event.get("kind")
        goal = None if event.get("goal") is None else np.asarray(event["goal"], dtype=float)
        if kind == "start":
            if open_start is not None:
                notes.append(f"marker 'start' at row {open_start} has no 'stop': ignored")
            open_start, open_goal = int(row), goal
        elif kind == "stop":
            if open_start is None:
                notes.append(f"marker 'stop' at row {row} has no 'start': ignored")
                continue
            stop = min(int(row) + 1, n_rows)
            segments.append(Segment(open_start, stop, goal if goal is not None else open_goal, "events"))
            open_start = None
        elif kind == "discard":
            if segments:
                dropped = segments.pop()
                notes.append(f"demo at rows {dropped.start}..{dropped.stop} discarded by its marker")
        else:
            notes.append(f"unknown marker kind {kind!r}: ignored")
    if open_start is not None:
        notes.append(f"marker 'start' at row {open_start} has no 'stop': ignored")
    return Segmentation(segments, notes)


def find_rests(
    fields: np.ndarray,
    times_s: np.ndarray,
    wrist_at: Callable[[np.ndarray], np.ndarray],
    placement: Placement,
    first_row: int = 0,
) -> Rests:
    """The still holds after ``first_row`` (the calibration), placed in the env world.

    Args:
        fields: ``(N, 28)`` datagram fields in time order.
        times_s: their watch times (:func:`watchdemo.record.protocol.watch_time_s`).
        wrist_at: body-frame wrist positions ``(K, 3)`` at rows ``(K,)`` (the pose model's).
        placement: the session's placement.
        first_row: rows before it are not searched.
    """
    holds = [(a, b) for a, b in still_holds(fields, times_s, REST) if b > first_row]
    if not holds:
        return Rests([], np.zeros((0, 3)), np.zeros(0, dtype=bool))
    positions = placement.body_to_world(np.stack([_hold_position(wrist_at, a, b) for a, b in holds]))
    directions = np.stack([_forearm_direction(fields, a, b) for a, b in holds])
    long_enough = np.array([times_s[b - 1] - times_s[a] >= START_REST_S for a, b in holds])
    return Rests(holds, positions, _start_posture(directions, long_enough))


def segment_by_motion(rests: Rests, times_s: np.ndarray) -> Segmentation:
    """Demos found from the motion: excursions from the start position to a rest on a shelf board.

    Each demo's goal is its final rest snapped onto the board (:func:`snap_goal`).
    """
    notes: list[str] = []
    if len(rests.holds) < 2:
        return Segmentation([], ["no rests found in the motion: is this a shelf-placement session?"])
    if rests.start_position is None:
        return Segmentation([], ["the person never came back to one place to rest: no start position, no demos"])
    segments: list[Segment] = []
    leave = None  # index of the start hold the current excursion left from
    margin = _rows_for(times_s, MARGIN_S)
    for index, (a, b) in enumerate(rests.holds):
        if rests.at_start[index]:
            if leave is not None and index - leave > 1:
                t = times_s[rests.holds[leave][1] - 1]
                notes.append(f"movement at {t - times_s[0]:.1f} s went back to the start without resting on a shelf board: skipped")
            leave = index
            continue
        goal = snap_goal(rests.positions[index])
        if leave is None or goal is None:
            continue
        start = max(rests.holds[leave][1] - margin, rests.holds[leave][0])
        segments.append(Segment(start, min(a + margin, b), goal, "motion"))
        leave = None
    if len(notes) > len(segments):
        notes.append(
            f"{len(notes)} of {len(notes) + len(segments)} movements from the start did not rest on a shelf board as "
            "estimated: is the watch on the left wrist, worn as the app expects, and is the session's placement right?"
        )
    return Segmentation(segments, notes)


def check_segments(segmentation: Segmentation, times_s: np.ndarray) -> Segmentation:
    """Drop demos that are too short, too long or span a long gap in the data, each with a note."""
    gap_rows = gaps(times_s)
    kept: list[Segment] = []
    notes = list(segmentation.notes)
    for segment in segmentation.segments:
        begin = times_s[segment.start] - times_s[0]
        duration = times_s[segment.stop - 1] - times_s[segment.start]
        crossing = gap_rows[(gap_rows > segment.start) & (gap_rows < segment.stop)]
        if duration < MIN_DEMO_S:
            notes.append(f"demo at {begin:.1f} s lasts only {duration:.2f} s (< {MIN_DEMO_S} s): skipped")
        elif duration > MAX_DEMO_S:
            notes.append(f"demo at {begin:.1f} s lasts {duration:.1f} s (> {MAX_DEMO_S} s), longer than one placement: skipped")
        elif len(crossing):
            lost = float(np.max(times_s[crossing] - times_s[crossing - 1]))
            notes.append(f"demo at {begin:.1f} s has a {lost:.2f} s gap in the data (datagrams lost): skipped")
        else:
            kept.append(segment)
    return Segmentation(kept, notes)


def _hold_position(wrist_at: Callable[[np.ndarray], np.ndarray], start: int, stop: int) -> np.ndarray:
    """Mean wrist position over the middle of a hold (a few rows suffice: the arm is still)."""
    rows = np.unique(np.linspace(start + (stop - start) // 4, stop - 1 - (stop - start) // 4, 5).astype(int))
    return np.asarray(wrist_at(rows)).mean(axis=0)


def _forearm_direction(fields: np.ndarray, start: int, stop: int) -> np.ndarray:
    """Mean direction of the watch's x axis (along the forearm) in East-North-Up over a hold.

    It does not change with the forearm's twist, which people vary from rest to rest.
    """
    quats = np.asarray(fields[start:stop, ROTVEC], dtype=float)
    quats = quats * np.where(quats @ quats[0] < 0.0, -1.0, 1.0)[:, None]
    direction = quat_to_matrix(quat_normalize(quats.mean(axis=0)))[:, 0]
    return direction / np.linalg.norm(direction)


def _start_posture(directions: np.ndarray, long_enough: np.ndarray) -> np.ndarray:
    """Which holds are rests at the start: long holds in the posture the person comes back to most."""
    same = (directions @ directions.T > np.cos(np.radians(SAME_POSTURE_DEG))) & long_enough[None] & long_enough[:, None]
    return same[np.argmax(same.sum(axis=1))]


def _rows_for(times_s: np.ndarray, seconds: float) -> int:
    return max(int(round(seconds / max(float(np.median(np.diff(times_s))), 1e-3))), 1)
