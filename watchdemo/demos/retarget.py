"""From a demo's wrist path in the body frame to a tool-point path in the env, at the env's rate.

Steps, each one plain and stated in the demo's record (nothing is corrected silently):

1. Place: body frame to env world with the session's :class:`~watchdemo.demos.placement.Placement`
   (shoulder position and facing; its scale and offset where the session states them).
2. Smooth: resample onto a regular grid of the watch's clock and low-pass it forwards and
   backwards (zero phase: no lag, no overshoot at the ends).
3. Goal: from the markers, or where the wrist came to rest, snapped onto the shelf board it rests
   on (board top plus half the cube) and kept inside the shelf's walls.
4. Anchor: the robot starts every episode with the cube at the env's start position and must end
   at the goal, so the path's two ends are moved there, the offsets blended in smoothly over the
   demo (minimum-jerk weights); the size of both corrections is recorded. Where the pose
   model's error would run the path into the shelf's panels, it is kept in front of them until it
   is level with the goal's compartment (the largest such move is recorded too).
5. Time: resample to the env's control period, slower where the path is faster than the arm can
   follow, faster where it is longer than the episode allows (the factor is recorded), so that
   every demo fits the fixed horizon with time to release the cube and let it settle.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.signal import butter, sosfiltfilt

from watchdemo.demos.placement import Placement
from watchdemo.envs.controllers import CARRY_CLEARANCE
from watchdemo.envs.goals import (
    BOARD_TOPS,
    CUBE_HALF,
    DIVIDER_FRONT_X,
    PANEL_THICKNESS,
    SHELF_BACK_X,
    SHELF_FRONT_X,
    SHELF_HALF_WIDTH,
    TOP_UNDERSIDE_Z,
)

#: Grid on which paths are smoothed, Hz.
SMOOTH_RATE_HZ = 100.0
#: Cut-off of the zero-phase low-pass, Hz (people's reaching motion lies well below it).
SMOOTH_CUTOFF_HZ = 2.0
#: A rest counts as on a board when it is this close to the board's goal height ...
BOARD_TOLERANCE_M = 0.10
#: ... and no further than this in front of the shelf or beyond its sides.
SHELF_TOLERANCE_M = 0.08
#: The last part of a demo averaged for where the wrist came to rest.
REST_AVERAGE_S = 0.1
#: Room the gripper needs around the cube: in front of the shelf, beside the walls, under a panel,
#: above the board (the release point is :data:`CARRY_CLEARANCE` above the goal).
FRONT_GAP_M = 0.015
SIDE_GAP_M = 0.03
CEILING_GAP_M = 0.03
FLOOR_GAP_M = 0.006
#: Distance in front of the shelf over which the final approach is drawn into the compartment.
APPROACH_M = 0.06
#: Goals stay this far inside the shelf's front and in front of its dividers.
GOAL_INSET_M = 0.01
#: Control steps kept free after the release, so the cube can fall and settle before the horizon.
SETTLE_STEPS = 6
#: Fraction of the env's top speed a retargeted path may ask for (the rest is tracking margin).
SPEED_MARGIN = 0.9


@dataclasses.dataclass(frozen=True)
class EnvTiming:
    """What retargeting needs to know of the env: control period, horizon and travel per step."""

    period_s: float
    horizon: int
    step_length_m: float

    @classmethod
    def of(cls, env) -> EnvTiming:
        """The timing of a ShelfPlace env (flattened or not)."""
        base = env.unwrapped
        return cls(period_s=float(base.dt), horizon=int(base.horizon), step_length_m=float(base.step_length))

    @property
    def max_motion_steps(self) -> int:
        """Control steps a demo's motion may take, leaving :data:`SETTLE_STEPS` after the release."""
        return self.horizon - SETTLE_STEPS


@dataclasses.dataclass(frozen=True)
class RetargetedPath:
    """A demo's tool-point path in the env world frame, ready to be replayed.

    Attributes:
        path: ``(T + 1, 3)`` tool-point positions at the env's control period, start to goal
            (``T`` control steps of motion; the episode's remaining steps hold still).
        goal: ``(3,)`` the demo's goal on its board.
        wrist_world: ``(K, 3)`` the smoothed, placed wrist path at the demo's own datagrams,
            before anchoring (what the pose model saw, in the env world).
        start_correction_m, goal_correction_m: how far the path's start and end were moved.
        clearance_correction_m: the largest move that kept the path out of the shelf's panels.
        time_scale: how many times faster than demonstrated the path is played (1: as shown).
    """

    path: np.ndarray
    goal: np.ndarray
    wrist_world: np.ndarray
    start_correction_m: float
    goal_correction_m: float
    clearance_correction_m: float
    time_scale: float


def snap_goal(point_world: np.ndarray) -> np.ndarray | None:
    """The goal on the shelf board a resting wrist is on, or None if it is on no board.

    The height becomes the board's top plus half the cube; x and y are kept, moved inside the
    shelf's walls and in front of its dividers where they lie beyond them.
    """
    x, y, z = np.asarray(point_world, dtype=float)
    heights = np.asarray(BOARD_TOPS) + CUBE_HALF
    board = int(np.argmin(np.abs(heights - z)))
    inside = SHELF_HALF_WIDTH - PANEL_THICKNESS - CUBE_HALF
    on_shelf = SHELF_FRONT_X - SHELF_TOLERANCE_M <= x <= SHELF_BACK_X and abs(y) <= SHELF_HALF_WIDTH + SHELF_TOLERANCE_M
    if abs(heights[board] - z) > BOARD_TOLERANCE_M or not on_shelf:
        return None
    depth = (SHELF_FRONT_X + CUBE_HALF + GOAL_INSET_M, DIVIDER_FRONT_X - CUBE_HALF - GOAL_INSET_M)
    return np.array([np.clip(x, *depth), np.clip(y, -inside, inside), heights[board]])


def keep_clear(path: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, float]:
    """``path`` kept out of the shelf's panels: it enters only straight into the goal's compartment.

    The pose model's error can put a path a few centimetres into a wall, a board's edge or a
    divider, where the robot would strike it. On the final approach (from the last time the path
    is :data:`APPROACH_M` in front of the shelf) the path is drawn into the opening of the goal's
    compartment, fully by the time it reaches the shelf's front (less room for the cube and
    gripper); before that, no point goes beyond the front. No point goes deeper than the
    dividers' front. Returns the path and the largest move (metres), which the demo's record states.
    """
    heights = np.asarray(BOARD_TOPS) + CUBE_HALF
    board = int(np.argmin(np.abs(heights - goal[2])))
    ceiling = BOARD_TOPS[board + 1] - PANEL_THICKNESS if board + 1 < len(BOARD_TOPS) else TOP_UNDERSIDE_Z
    half_opening = max(SHELF_HALF_WIDTH - PANEL_THICKNESS - CUBE_HALF - SIDE_GAP_M, abs(float(goal[1])))
    low, high = BOARD_TOPS[board] + CUBE_HALF + FLOOR_GAP_M, ceiling - CUBE_HALF - CEILING_GAP_M
    front = SHELF_FRONT_X - CUBE_HALF - FRONT_GAP_M
    deepest = max(DIVIDER_FRONT_X - CUBE_HALF - GOAL_INSET_M, float(goal[0]))
    clear = np.array(path, dtype=float)
    clear[:, 0] = np.minimum(clear[:, 0], deepest)
    far = np.flatnonzero(clear[:, 0] < front - APPROACH_M)
    approach = np.arange(len(clear)) > (far[-1] if len(far) else -1)
    # A path that starts within the approach distance is drawn in from its start, which stays put.
    ramp_from = front - APPROACH_M if len(far) else min(max(front - APPROACH_M, clear[0, 0]), front - 1e-3)
    weight = np.where(approach, np.clip((clear[:, 0] - ramp_from) / (front - ramp_from), 0.0, 1.0), 0.0)
    opening = np.column_stack([np.clip(clear[:, 1], -half_opening, half_opening), np.clip(clear[:, 2], low, high)])
    clear[:, 1:] += weight[:, None] * (opening - clear[:, 1:])
    clear[~approach, 0] = np.minimum(clear[~approach, 0], front)
    return clear, float(np.linalg.norm(clear - path, axis=1).max(initial=0.0))


def smooth_path(times_s: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points ``(K, 3)`` at irregular ``times_s`` on a regular grid, low-passed with zero phase.

    Returns the grid's times (from 0) and the smoothed points.
    """
    times = np.asarray(times_s, dtype=float) - float(times_s[0])
    grid = np.arange(0.0, times[-1] + 0.5 / SMOOTH_RATE_HZ, 1.0 / SMOOTH_RATE_HZ)
    regular = np.stack([np.interp(grid, times, points[:, k]) for k in range(3)], axis=1)
    sos = butter(2, SMOOTH_CUTOFF_HZ, fs=SMOOTH_RATE_HZ, output="sos")
    if len(grid) <= 3 * (2 * len(sos) + 1):
        return grid, regular
    return grid, sosfiltfilt(sos, regular, axis=0, padtype="constant")


def resample(times_s: np.ndarray, points: np.ndarray, timing: EnvTiming) -> tuple[np.ndarray, float]:
    """Points at the env's control period from the first to the last: ``(T + 1, 3)``.

    The path keeps its demonstrated timing where the arm can follow it: it is slowed down where
    it would ask for more than :data:`SPEED_MARGIN` of the top speed on any axis, and sped up where
    it would not fit in :attr:`EnvTiming.max_motion_steps`. Returns the points and the time scale
    (demonstrated duration over replayed duration; 1.0 when played as shown).
    """
    duration = float(times_s[-1] - times_s[0])
    axis_speed = np.abs(np.diff(points, axis=0)).max(initial=0.0) / max(float(np.min(np.diff(times_s))), 1e-6)
    allowed = SPEED_MARGIN * timing.step_length_m / timing.period_s
    replayed = duration * max(1.0, axis_speed / allowed)
    steps = int(np.clip(np.ceil(replayed / timing.period_s - 1e-9), 1, timing.max_motion_steps))
    grid = np.linspace(times_s[0], times_s[-1], steps + 1)
    resampled = np.stack([np.interp(grid, times_s, points[:, k]) for k in range(3)], axis=1)
    return resampled, duration / (steps * timing.period_s)


def release_point(goal: np.ndarray) -> np.ndarray:
    """Where the tool lets go of the cube for ``goal``: just above it, so the cube is set down, not pushed."""
    return np.asarray(goal, dtype=float) + np.array([0.0, 0.0, CARRY_CLEARANCE])


def anchor(path: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """``path`` with its first point moved to ``start`` and its last to ``goal``, blended smoothly."""
    s = np.linspace(0.0, 1.0, len(path))[:, None]
    weight = 10 * s**3 - 15 * s**4 + 6 * s**5  # minimum jerk: no kinks where the blend begins or ends
    return path + (1.0 - weight) * (start - path[0]) + weight * (goal - path[-1])


def retarget(
    times_s: np.ndarray,
    wrist_body: np.ndarray,
    placement: Placement,
    start_world: np.ndarray,
    timing: EnvTiming,
    goal: np.ndarray | None = None,
) -> RetargetedPath | None:
    """Retarget one demo (see the module docstring); None if it does not end on a shelf board.

    Args:
        times_s: ``(K,)`` watch times of the demo's datagrams.
        wrist_body: ``(K, 3)`` wrist positions, body frame (the pose model's mean).
        placement: where the person stood.
        start_world: where the env's episodes start the tool point.
        timing: the env's control period, horizon and speed limit.
        goal: the demo's goal when the markers state it; found from the rest otherwise.
    """
    world = placement.body_to_world(wrist_body)
    grid, smooth = smooth_path(times_s, world)
    if goal is None:
        goal = snap_goal(smooth[grid >= grid[-1] - REST_AVERAGE_S].mean(axis=0))
        if goal is None:
            return None
    goal = np.asarray(goal, dtype=float)
    path, scale = resample(grid, smooth, timing)
    wrist_world = np.stack([np.interp(times_s - times_s[0], grid, smooth[:, k]) for k in range(3)], axis=1)
    start, end = np.asarray(start_world, dtype=float), release_point(goal)
    clear, clearance = keep_clear(anchor(path, start, end), goal)
    return RetargetedPath(
        path=clear,
        goal=goal,
        wrist_world=wrist_world,
        start_correction_m=float(np.linalg.norm(start - path[0])),
        goal_correction_m=float(np.linalg.norm(end - path[-1])),
        clearance_correction_m=clearance,
        time_scale=scale,
    )
