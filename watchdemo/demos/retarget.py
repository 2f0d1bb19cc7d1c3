"""From a demo's wrist path in the body frame to a tool-point path in the env, at the env's rate.

Steps, each one plain and stated in the demo's record (nothing is corrected silently):

1. Place: body frame to env world with the session's :class:`~watchdemo.core.placement.Placement`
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
5. Time: drop the still lead-in and tail, resample to the env's control period, slower where the path is faster than the arm can
   follow, faster where it is longer than the episode allows (the factor is recorded), so that
   every demo fits the fixed horizon with time to release the cube and let it settle.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.signal import butter, sosfiltfilt

from watchdemo.core.paths import minimum_jerk
from watchdemo.core.placement import Placement
from watchdemo.envs.controllers import CARRY_CLEARANCE
from watchdemo.envs.goals import (
    BOARD_TOPS,
    CUBE_HALF,
    GOAL_HALF_Y,
    GOAL_X,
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
#: Extra room above a board's front edge while the cube passes over it.
EDGE_GAP_M = 0.015
#: Distance in front of the shelf over which the final approach is drawn into the compartment.
APPROACH_M = 0.12
#: Control steps over which a path that starts near the shelf is drawn level with the opening.
LIFT_STEPS = 5
#: Wrist speed below which the start and end of a demo count as still (and are not replayed).
MOVING_SPEED_M_S = 0.02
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
        demo_wrist_world: ``(K, 3)`` the same path anchored to the start and the goal: the wrist
            path the demo stands for (the tool path is this one, resampled and kept clear).
        start_correction_m, goal_correction_m: how far the path's start and end were moved.
        clearance_correction_m: the largest move that kept the path out of the shelf's panels.
        time_scale: how many times faster than demonstrated the path is played (1: as shown).
    """

    path: np.ndarray
    goal: np.ndarray
    wrist_world: np.ndarray
    demo_wrist_world: np.ndarray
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
    on_shelf = SHELF_FRONT_X - SHELF_TOLERANCE_M <= x <= SHELF_BACK_X and abs(y) <= SHELF_HALF_WIDTH + SHELF_TOLERANCE_M
    if abs(heights[board] - z) > BOARD_TOLERANCE_M or not on_shelf:
        return None
    return np.array([np.clip(x, *GOAL_X), np.clip(y, -GOAL_HALF_Y, GOAL_HALF_Y), heights[board]])


def keep_clear(path: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, float]:
    """``path`` kept out of the shelf's panels: it goes in only where the goal's compartment is open.

    The pose model's error can put a path a few centimetres into a wall, a board's edge or a
    divider, where the robot would strike it. A point that is not level with the opening of the
    goal's compartment (between its floor and ceiling and inside the side walls, with room for
    the cube and gripper) is drawn level with it on the final approach, over the last
    :data:`APPROACH_M` in front of the shelf; a point still not level is held back in front of
    the shelf, the further the more it is off (a funnel), so the path goes in only when level. No point goes deeper than the dividers' front. Returns the path and
    the largest move (metres), which the demo's record states.
    """
    heights = np.asarray(BOARD_TOPS) + CUBE_HALF
    board = int(np.argmin(np.abs(heights - goal[2])))
    ceiling = BOARD_TOPS[board + 1] - PANEL_THICKNESS if board + 1 < len(BOARD_TOPS) else TOP_UNDERSIDE_Z
    half_opening = max(SHELF_HALF_WIDTH - PANEL_THICKNESS - CUBE_HALF - SIDE_GAP_M, abs(float(goal[1])))
    high = ceiling - CUBE_HALF - CEILING_GAP_M
    front = SHELF_FRONT_X - CUBE_HALF - FRONT_GAP_M
    deepest = max(GOAL_X[1], float(goal[0]))
    clear = np.array(path, dtype=float)
    clear[:, 0] = np.minimum(clear[:, 0], deepest)
    # Higher over the board's front edge, down to the release height once the cube is over the board.
    over_board = np.clip((clear[:, 0] - front) / (SHELF_FRONT_X + CUBE_HALF - front), 0.0, 1.0)
    low = BOARD_TOPS[board] + CUBE_HALF + FLOOR_GAP_M + EDGE_GAP_M * (1.0 - over_board)
    # The final approach, from the last point well in front of the shelf, is drawn level with the
    # opening as it nears the front ...
    far = np.flatnonzero(clear[:, 0] < front - APPROACH_M)
    approach = np.arange(len(clear)) > (far[-1] if len(far) else 0)
    weight = np.where(approach, np.clip((clear[:, 0] - front + APPROACH_M) / APPROACH_M, 0.0, 1.0), 0.0)
    weight *= np.minimum(np.arange(len(clear)) / LIFT_STEPS, 1.0)  # the start stays put, the lift is gradual
    level = np.column_stack([np.clip(clear[:, 1], -half_opening, half_opening), np.clip(clear[:, 2], low, high)])
    clear[:, 1:] += weight[:, None] * (level - clear[:, 1:])
    # ... and whatever is still not level waits in front of the shelf.
    off_y = np.maximum(np.abs(clear[:, 1]) - half_opening, 0.0)
    off_z = np.maximum(low - clear[:, 2], 0.0) + np.maximum(clear[:, 2] - high, 0.0)
    off = np.hypot(off_y, off_z)
    limit = np.where(off > 0.0, front - np.minimum(off, APPROACH_M), deepest)
    limit = np.maximum(limit, min(clear[0, 0], front))  # never back past the start, which stays put
    clear[:, 0] = np.minimum(clear[:, 0], limit)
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


def _moving_span(times_s: np.ndarray, points: np.ndarray) -> slice:
    """The part of a path from the wrist's first to its last motion faster than :data:`MOVING_SPEED_M_S`.

    The still lead-in and tail would only take steps from the episode's fixed horizon.
    """
    speed = np.linalg.norm(np.gradient(points, times_s, axis=0), axis=1)
    moving = np.flatnonzero(speed > MOVING_SPEED_M_S)
    if len(moving) < 2:
        return slice(0, len(points))
    return slice(int(moving[0]), int(moving[-1]) + 1)


def within_speed(path: np.ndarray, timing: EnvTiming, time_scale: float) -> tuple[np.ndarray, float]:
    """``path`` played slower where its corrections made a step faster than the arm follows closely.

    Returns the path, resampled evenly in time to more steps (at most the episode allows), and
    the time scale updated to match.
    """
    steps = len(path) - 1
    fastest = np.abs(np.diff(path, axis=0)).max(initial=0.0) / (SPEED_MARGIN * timing.step_length_m)
    wanted = int(min(np.ceil(steps * fastest - 1e-9), timing.max_motion_steps))
    if wanted <= steps:
        return path, time_scale
    grid = np.linspace(0.0, steps, wanted + 1)
    slower = np.stack([np.interp(grid, np.arange(steps + 1), path[:, k]) for k in range(3)], axis=1)
    return slower, time_scale * steps / wanted


def release_point(goal: np.ndarray) -> np.ndarray:
    """Where the tool lets go of the cube for ``goal``: just above it, so the cube is set down, not pushed."""
    return np.asarray(goal, dtype=float) + np.array([0.0, 0.0, CARRY_CLEARANCE])


def anchor(path: np.ndarray, start: np.ndarray, goal: np.ndarray, span: slice | None = None) -> np.ndarray:
    """``path`` with the first point of ``span`` moved to ``start`` and its last to ``goal``.

    The two offsets are blended smoothly along the span (minimum-jerk weights: no kinks where the
    blend begins or ends) and held outside it; ``span`` defaults to the whole path.
    """
    first, last = (0, len(path) - 1) if span is None else (span.start, span.stop - 1)
    s = np.clip((np.arange(len(path)) - first) / max(last - first, 1), 0.0, 1.0)[:, None]
    weight = minimum_jerk(s)
    return path + (1.0 - weight) * (start - path[first]) + weight * (goal - path[last])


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
    moving = _moving_span(grid, smooth)
    path, scale = resample(grid[moving], smooth[moving], timing)
    start, end = np.asarray(start_world, dtype=float), release_point(goal)
    # The wrist rests on the cube at the start and sets it down on the goal.
    anchored = anchor(smooth, start, goal, moving)
    wrist_world, demo_wrist_world = (
        np.stack([np.interp(times_s - times_s[0], grid, points[:, k]) for k in range(3)], axis=1)
        for points in (smooth, anchored)
    )
    clear, clearance = keep_clear(anchor(path, start, end), goal)
    clear, scale = within_speed(clear, timing, scale)
    return RetargetedPath(
        path=clear,
        goal=goal,
        wrist_world=wrist_world,
        demo_wrist_world=demo_wrist_world,
        start_correction_m=float(np.linalg.norm(start - path[0])),
        goal_correction_m=float(np.linalg.norm(end - path[-1])),
        clearance_correction_m=clearance,
        time_scale=scale,
    )
