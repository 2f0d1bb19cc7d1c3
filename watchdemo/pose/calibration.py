"""The watch app's calibration: the body's facing direction and the pressure reference.

Every datagram carries the app's calibration in fields 23..27: a quaternion (the rotation vector
averaged over a calibration hold) and a pressure (averaged over the same hold). What the hold was
depends on the app's release (``docs/watch-protocol.md``, "Calibration"):

- ``current`` (the release users install today): the watch held level across the body, "parallel
  to Hip", screen up, before streaming; the app streams only after it, so every datagram carries
  it. Device y points forward in that hold: the facing direction is the heading of the
  calibration quaternion's **device-y** axis (as the seed authors' current code takes it), and the
  pressure reference is the watch's height in the hold, about waist height.
- ``older`` (the seed paper's procedure): the watch at chest height (pressure), then the arm
  stretched forward (orientation); device x points along the arm, so the facing direction is the
  heading of **device x**. Its pressure reference is moved down by :data:`CHEST_ABOVE_LEVEL_HOLD_M`,
  so that relative pressure means the same under both and one pose model serves both.

Nothing in a datagram says which release sent it. The session metadata's ``app_version`` does
(``watchdemo record --app-version``); without it, :func:`infer_convention` reads it off the
recording (the current app's stream starts at its calibration pose, watch level) and the
calibration says so in its notes. A recording without calibration fields is calibrated from its
own holds (:func:`estimate_calibration`).

The calibration also tells which wrist the watch is on (:func:`worn_wrist`), which the pose model
(made for the left arm) must know.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from watchdemo.core.errors import UserError
from watchdemo.core.rotations import (
    heading,
    mean_quaternion,
    quat_normalize,
    quat_to_matrix,
    rot_z,
)
from watchdemo.pose.holds import Stillness, still_holds
from watchdemo.record.protocol import (
    CAL_QUAT,
    CONVENTIONS,
    GRAV,
    HPA_PER_METRE,
    IMU_INDEX,
    LEVEL_GRAVITY_Z,
    LEVEL_WINDOW_S,
    ROTVEC,
)

_PRESSURE = IMU_INDEX["pressure"]
_CAL_PRESSURE = IMU_INDEX["cal_pressure"]
_DT = IMU_INDEX["dt"]
_GRAV_Z = IMU_INDEX["grav_z"]

#: An older release's calibration step: angular speed, averaged over a quarter second, below
#: 0.12 rad/s for at least 2 s (the app records three); stretches up to 0.5 s apart are one hold, so
#: a twitch (which the averaging widens to about a quarter of a second) does not end it.
CALIBRATION_HOLD = Stillness(window_s=0.25, gyro_max=0.12, min_hold_s=2.0, merge_gap_s=0.5)
#: Largest forearm pitch of the arm-forward hold, as the sine of the angle (30 degrees).
FORWARD_PITCH_MAX = 0.5
#: Longest gap between the chest hold and the forward hold.
MAX_GAP_S = 6.0
#: Only the start of a recording is searched for the calibration.
SEARCH_S = 60.0
#: In the chest hold, the calibrated forearm direction's sideways component beyond which the wrist
#: counts as known (left wrist: about -0.5 to -0.9; right wrist: as much, positive).
WRIST_SIDEWAYS_MIN = 0.25
#: How far the older releases' chest-height pressure reference lies above the current app's level
#: hold, for the virtual people (0.12 +- 0.05 m, ``level_hold_joints`` against ``chest_pose``).
CHEST_ABOVE_LEVEL_HOLD_M = 0.12
#: The current app streams from the end of its level hold: only this start of a recording is
#: searched for it.
LEVEL_SEARCH_S = 2.0
#: A stream that starts within this angle of its calibration quaternion, with gravity z at least
#: :data:`START_LEVEL_GRAVITY_Z`, starts at its calibration hold: the current app's behaviour.
START_POSE_MAX_DEG = 25.0
START_LEVEL_GRAVITY_Z = 9.0
#: Current convention: the mean forward component of the calibrated device-x axis over a recording
#: beyond which the wrist counts as known. The left forearm mostly points forward (the hand is in
#: front of the body); on the right wrist device x points up the forearm, to the elbow, so back.
WRIST_FORWARD_MIN = 0.15
#: A mid-stream change of the sent calibration is worth a note when it turns the facing direction
#: by more than this (the current app's update just after the tap barely moves it).
CHANGE_NOTED_DEG = 5.0


@dataclasses.dataclass(frozen=True)
class Calibration:
    """What the calibration found.

    Attributes:
        heading_rad: body facing direction, radians about Up from East (ENU).
        reference_pressure_hpa: pressure of the reference height (the current app's level hold).
        convention: the app release's calibration convention, one of :data:`CONVENTIONS`.
        source: ``"watch"`` (sent in the datagrams) or ``"estimated"`` (found in the recording).
        wrist: ``"left"`` or ``"right"``, the wrist the recording shows the watch on, or None
            when it does not show it (see :func:`worn_wrist`).
        convention_source: ``"metadata"`` (the session said which app) or ``"inferred"``.
        notes: what a user should know: an inferred convention and why, a contradiction between
            metadata and data, a calibration that changed mid-stream.
    """

    heading_rad: float
    reference_pressure_hpa: float
    convention: str = "current"
    source: str = "watch"
    wrist: str | None = None
    convention_source: str = "metadata"
    notes: tuple[str, ...] = ()

    def orientation(self, rotvec_quat: np.ndarray) -> np.ndarray:
        """Calibrated watch orientation ``(..., 3, 3)``: device frame into the body frame's axes.

        ``rot_z(-heading) @ R_enu_device``: the ENU orientation turned so the facing direction is x.
        """
        return self._facing @ quat_to_matrix(rotvec_quat)

    @functools.cached_property
    def _facing(self) -> np.ndarray:
        """``rot_z(-heading)``, made once: streaming turns every datagram by it."""
        return rot_z(-self.heading_rad)

    def relative_pressure(self, pressure_hpa: np.ndarray) -> np.ndarray:
        """Pressure relative to the reference height, hPa (negative above it)."""
        return np.asarray(pressure_hpa, dtype=float) - self.reference_pressure_hpa


def facing_heading(calibration_quat: np.ndarray, convention: str) -> float:
    """The body's facing direction (radians about Up from East) from a calibration quaternion."""
    return float(heading(quat_to_matrix(np.asarray(calibration_quat, dtype=float)), axis=1 if convention == "current" else 0))


def reference_pressure(cal_pressure_hpa: float, convention: str) -> float:
    """The pressure reference of a calibration pressure: the older chest reference moved down."""
    return float(cal_pressure_hpa) + (HPA_PER_METRE * CHEST_ABOVE_LEVEL_HOLD_M if convention == "older" else 0.0)


def _carries_calibration(fields: np.ndarray) -> np.ndarray:
    """Per row: whether fields 23..27 hold a calibration (not the app's "none" values)."""
    forward = fields[:, CAL_QUAT].astype(float)
    return (fields[:, _CAL_PRESSURE] != 0.0) | np.any(forward != np.array([1.0, 0.0, 0.0, 0.0]), axis=1)


def calibration_from_fields(fields: np.ndarray, convention: str = "current") -> Calibration | None:
    """The calibration the watch sent in fields 23..27, or None if no datagram carries one.

    When a recording holds several, the first is used for all of it: the current app replaces
    its calibration once more after the stream starts, at the next level hold however late, and
    that pose need not face forward (:func:`calibration_changes` finds where).
    """
    fields = np.asarray(fields)
    sent = _carries_calibration(fields)
    if not sent.any():
        return None
    row = fields[int(np.argmax(sent))]
    return Calibration(
        heading_rad=facing_heading(row[CAL_QUAT], convention),
        reference_pressure_hpa=reference_pressure(row[_CAL_PRESSURE], convention),
        convention=convention,
        source="watch",
    )


def calibration_changes(fields: np.ndarray) -> np.ndarray:
    """Rows at which the sent calibration (fields 23..27) changes from the row before."""
    block = np.asarray(fields)[:, CAL_QUAT.start : _CAL_PRESSURE + 1]
    changed = np.any(block[1:] != block[:-1], axis=1) & _carries_calibration(np.asarray(fields))[:-1]
    return np.flatnonzero(changed) + 1


def infer_convention(fields: np.ndarray) -> tuple[str | None, str]:
    """Which app release's calibration a recording shows, and the evidence in words.

    The current app streams only from the end of its level hold, with the calibration in every
    datagram: its first datagram carries a calibration and shows the watch still at that pose,
    level. The older releases calibrate in a separate step before streaming (and older recorders
    started streaming before it). None when the recording carries no calibration at all.
    """
    fields = np.asarray(fields, dtype=float)
    sent = _carries_calibration(fields)
    if not sent.any():
        return None, "the recording carries no calibration"
    if not sent[0]:
        return "older", "its first datagrams carry no calibration, which the current app always sends"
    first = fields[0]
    now, calibration = quat_normalize(first[ROTVEC]), quat_normalize(first[CAL_QUAT])
    angle = np.degrees(2 * np.arccos(np.clip(abs(now @ calibration), 0.0, 1.0)))
    level = first[_GRAV_Z]
    if angle <= START_POSE_MAX_DEG and level >= START_LEVEL_GRAVITY_Z:
        return "current", (
            f"its stream starts at the calibration pose ({angle:.0f} deg from it, gravity z {level:.1f} m/s2): "
            "the current app's level hold just before streaming"
        )
    return "older", (
        f"its stream starts {angle:.0f} deg from the calibration pose (gravity z {level:.1f} m/s2), where the "
        "current app's starts at it"
    )


def calibration_holds(fields: np.ndarray) -> tuple[slice, slice] | None:
    """The central parts of the chest-height and arm-forward holds, or None if there are none.

    They are the first pair of consecutive still holds, at most :data:`MAX_GAP_S` apart, within the
    first :data:`SEARCH_S` seconds, whose second hold has the forearm (device x) level, as it is when
    the arm is stretched forward.
    """
    fields = np.asarray(fields, dtype=float)
    elapsed = np.cumsum(np.clip(fields[:, _DT], 0.0, 0.1))
    holds = [h for h in still_holds(fields, elapsed, CALIBRATION_HOLD) if elapsed[h[0]] < SEARCH_S]
    for (chest_start, chest_stop), (fwd_start, fwd_stop) in zip(holds, holds[1:]):
        gap = elapsed[fwd_start] - elapsed[chest_stop - 1]
        gravity = fields[fwd_start:fwd_stop, GRAV].mean(axis=0)
        level = abs(gravity[0]) < FORWARD_PITCH_MAX * np.linalg.norm(gravity)
        if gap <= MAX_GAP_S and level:
            return _middle(chest_start, chest_stop), _middle(fwd_start, fwd_stop)
    return None


def level_hold(fields: np.ndarray) -> slice | None:
    """The current app's calibration window in a recording: the last :data:`LEVEL_WINDOW_S` of its
    first level stretch (gravity z >= :data:`LEVEL_GRAVITY_Z` for at least that long) starting in
    the first :data:`LEVEL_SEARCH_S` seconds, or None."""
    fields = np.asarray(fields, dtype=float)
    elapsed = np.cumsum(np.clip(fields[:, _DT], 0.0, 0.1))
    level = np.concatenate([[False], fields[:, _GRAV_Z] >= LEVEL_GRAVITY_Z, [False]])
    edges = np.flatnonzero(np.diff(level.astype(int)))
    for start, stop in zip(edges[::2], edges[1::2]):
        if elapsed[start] > LEVEL_SEARCH_S:
            break
        if elapsed[stop - 1] - elapsed[start] >= LEVEL_WINDOW_S:
            first = int(np.searchsorted(elapsed[start:stop], elapsed[stop - 1] - LEVEL_WINDOW_S)) + start
            return slice(first, int(stop))
    return None


def estimate_calibration(fields: np.ndarray, convention: str = "current") -> Calibration:
    """Calibrate from the recording's own holds, as the app would have; :class:`UserError` if none.

    ``current``: the first level hold (:func:`level_hold`); ``older``: the chest-height and
    arm-forward holds (:func:`calibration_holds`).
    """
    fields = np.asarray(fields, dtype=float)
    if convention == "current":
        hold = level_hold(fields)
        if hold is None:
            raise UserError(
                "the recording carries no calibration and none could be found in it: hold the watch level to the "
                "ground and parallel to the hip until the app shows 'Posture Good', then start streaming"
            )
        quat, pressure = mean_quaternion(fields[hold, ROTVEC]), fields[hold, _PRESSURE].mean()
    else:
        holds = calibration_holds(fields)
        if holds is None:
            raise UserError(
                "the recording carries no calibration and none could be found in it: calibrate the watch "
                "(hold it at chest height, then stretch the arm forward, 3 s each) at the start of the recording"
            )
        chest, forward = holds
        quat, pressure = mean_quaternion(fields[forward, ROTVEC]), fields[chest, _PRESSURE].mean()
    return Calibration(
        heading_rad=facing_heading(quat, convention),
        reference_pressure_hpa=reference_pressure(pressure, convention),
        convention=convention,
        source="estimated",
    )


def worn_wrist(fields: np.ndarray, calibration: Calibration) -> str | None:
    """Which wrist the watch is on, or None when the recording does not show it.

    ``older``: held at the chest, the forearm crosses the body: from the left wrist the calibrated
    device x points to the body's right; on the right wrist the arm-forward step, taken along a
    device x that points to the elbow, turns the calibrated frame so that it points to the left.

    ``current``: the level hold looks the same from either wrist (device x to the right, y
    forward), so the hold cannot tell; the motion can. Device x points to the hand on the left
    wrist and to the elbow on the right one, and hands work in front of the body: the calibrated
    device x points forward on average from the left wrist and backward from the right.
    """
    fields = np.asarray(fields, dtype=float)
    if calibration.convention == "current":
        forward = calibration.orientation(fields[:, ROTVEC])[:, 0, 0].mean()
        if forward >= WRIST_FORWARD_MIN:
            return "left"
        return "right" if forward <= -WRIST_FORWARD_MIN else None
    holds = calibration_holds(fields)
    if holds is None:
        return None
    forearm = calibration.orientation(mean_quaternion(fields[holds[0], ROTVEC]))[:, 0]
    if forearm[1] <= -WRIST_SIDEWAYS_MIN:
        return "left"
    if forearm[1] >= WRIST_SIDEWAYS_MIN:
        return "right"
    return None


def calibrate(fields: np.ndarray, app_version: str | None = None) -> Calibration:
    """The recording's calibration, under the convention of ``app_version`` (from the session
    metadata) or, where that is missing or not one of :data:`CONVENTIONS`, the one the recording
    shows; with the wrist it shows and notes on anything a user should know."""
    fields = np.asarray(fields, dtype=float)
    inferred, evidence = infer_convention(fields)
    notes = []
    if app_version in CONVENTIONS:
        convention, convention_source = str(app_version), "metadata"
        if inferred not in (None, convention):
            notes.append(
                f"the session metadata says app_version {convention!r}, but the recording looks like the {inferred} "
                f"app's calibration ({evidence}): calibrated as {convention!r}; record with --app-version {inferred} "
                "if that is right"
            )
    else:
        stated = f" (the metadata says {app_version!r})" if app_version else ""
        convention = inferred or ("current" if level_hold(fields) is not None else "older")
        convention_source = "inferred"
        notes.append(f"app version not stated{stated}: calibrated as the {convention} app does, since {evidence}")
    calibration = calibration_from_fields(fields, convention)
    if calibration is None:
        calibration = estimate_calibration(fields, convention)
        notes.append("the watch sent no calibration: estimated from the recording's own calibration hold")
    turned = [row for row in calibration_changes(fields) if _turn_deg(fields[row], calibration) > CHANGE_NOTED_DEG]
    if turned:
        elapsed = np.cumsum(np.clip(fields[:, _DT], 0.0, 1.0)) - min(fields[0, _DT], 1.0)
        at = ", ".join(f"{elapsed[row]:.1f} s ({_turn_deg(fields[row], calibration):.0f} deg)" for row in turned[:3])
        notes.append(f"the watch's calibration changed during the recording (at {at}): the first one is used")
    return dataclasses.replace(
        calibration,
        wrist=worn_wrist(fields, calibration),
        convention_source=convention_source,
        notes=tuple(notes),
    )


def _turn_deg(row: np.ndarray, calibration: Calibration) -> float:
    """How far the facing direction of a row's sent calibration is from ``calibration``'s, degrees."""
    turn = facing_heading(row[CAL_QUAT], calibration.convention) - calibration.heading_rad
    return float(abs(np.degrees(np.angle(np.exp(1j * turn)))))


def _middle(start: int, stop: int) -> slice:
    """The central 80 % of a hold: its edges may still carry the motion into or out of it."""
    trim = (stop - start) // 10
    return slice(start + trim, stop - trim)


def require_left_wrist(calibration: Calibration, handedness: str | None, source: str) -> None:
    """Refuse a recording from the right wrist, by its metadata or by what the recording shows.

    The pose model knows the left arm only; on a right-wrist recording it would produce a
    plausible-looking but wrong arm. ``source`` names the recording in the message.
    """
    if handedness == "right":
        raise UserError(
            f"{source}: the session metadata says handedness 'right' (watch on the right wrist), but the pose "
            "model knows the left arm only: record with the watch on the left wrist"
        )
    if calibration.wrist == "right":
        evidence = (
            "the watch's x axis pointed mostly backwards, to the elbow"
            if calibration.convention == "current"
            else "held at chest height, the forearm pointed to the body's left"
        )
        raise UserError(
            f"{source}: the recording shows the watch on the right wrist ({evidence}), but the pose model knows "
            "the left arm only: wear the watch on the left wrist, calibrate and record again"
        )
