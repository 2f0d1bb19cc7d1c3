"""Where a policy generalises: success by region of the shelf, and inside versus outside the demos' hull.

* Regions: each board's goal region (:data:`watchdemo.envs.goals.GOAL_X`, ``GOAL_HALF_Y``) cut into
  a grid of cells, :data:`REGION_X_CELLS` deep by :data:`REGION_Y_CELLS` across; per cell the goals
  that fell in it and the share placed. ``plots.regions_figure`` draws it as a heat map.
* The demos' hull: a goal is inside when it lies on a board that demos placed cubes on, within
  :data:`HULL_TOLERANCE` of the convex hull of those demos' goals (in x, y; on one board the
  height is fixed). Six demos three across on a line make a hull that is a segment: everything
  off that line by more than the tolerance is extrapolation, and is reported as such.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from watchdemo.envs.goals import BOARD_TOPS, GOAL_HALF_Y, GOAL_X, board_of

#: Cells of the region grid on each board: deep (x) and across (y).
REGION_X_CELLS = 2
REGION_Y_CELLS = 6
#: Distance (m) from the demos' hull within which a goal still counts as inside it.
HULL_TOLERANCE = 0.01


def region_edges() -> tuple[np.ndarray, np.ndarray]:
    """Cell edges of the region grid: ``(REGION_X_CELLS + 1,)`` in x and ``(REGION_Y_CELLS + 1,)`` in y."""
    return np.linspace(*GOAL_X, REGION_X_CELLS + 1), np.linspace(-GOAL_HALF_Y, GOAL_HALF_Y, REGION_Y_CELLS + 1)


def success_grid(goals: np.ndarray, success: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Goal counts and success rates (NaN where no goal fell) per board and cell, each ``(boards, x cells, y cells)``."""
    x_edges, y_edges = region_edges()
    shape = (len(BOARD_TOPS), REGION_X_CELLS, REGION_Y_CELLS)
    counts, placed = np.zeros(shape), np.zeros(shape)
    for goal, ok in zip(goals, success):
        board = board_of(goal)
        if board is None:
            continue
        i = int(np.clip(np.searchsorted(x_edges, goal[0], side="right") - 1, 0, REGION_X_CELLS - 1))
        j = int(np.clip(np.searchsorted(y_edges, goal[1], side="right") - 1, 0, REGION_Y_CELLS - 1))
        counts[board, i, j] += 1
        placed[board, i, j] += bool(ok)
    with np.errstate(invalid="ignore", divide="ignore"):
        return counts, np.where(counts > 0, placed / counts, np.nan)


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    edge = b - a
    length = float(edge @ edge)
    t = np.zeros(len(points)) if length == 0 else np.clip((points - a) @ edge / length, 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * edge), axis=1)


def hull_distance(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Distance of each 2-D point ``(N, 2)`` to the convex hull of ``corners`` ``(M, 2)`` (0 inside).

    A hull of collinear corners is the segment between the extreme two; of one corner, that point.
    """
    from scipy.spatial import ConvexHull

    points, corners = np.atleast_2d(points).astype(float), np.unique(np.atleast_2d(corners).astype(float), axis=0)
    centred = corners - corners.mean(axis=0)
    if len(corners) >= 3 and np.linalg.matrix_rank(centred, tol=1e-6) == 2:
        vertices = corners[ConvexHull(corners).vertices]  # counter-clockwise
        edges = list(zip(vertices, np.roll(vertices, -1, axis=0)))
        cross = [(b - a)[0] * (points - a)[:, 1] - (b - a)[1] * (points - a)[:, 0] for a, b in edges]
        inside = np.all(np.array(cross) >= -1e-12, axis=0)
    else:
        along = centred @ (np.linalg.svd(centred)[2][0] if len(corners) > 1 else np.zeros(2))
        edges = [(corners[np.argmin(along)], corners[np.argmax(along)])]
        inside = np.zeros(len(points), dtype=bool)
    distance = np.min([_segment_distance(points, a, b) for a, b in edges], axis=0)
    return np.where(inside, 0.0, distance)


def outside_hull(goals: np.ndarray, demo_goals: np.ndarray) -> np.ndarray:
    """Whether each goal lies outside the demos' hull on its board (see the module docstring)."""
    goals, demo_goals = np.atleast_2d(goals), np.atleast_2d(demo_goals)
    boards = np.array([board_of(g) for g in goals], dtype=object)
    demo_boards = np.array([board_of(g) for g in demo_goals], dtype=object)
    outside = np.ones(len(goals), dtype=bool)
    for board in set(demo_boards.tolist()) - {None}:
        mine = boards == board
        if mine.any():
            corners = demo_goals[demo_boards == board, :2]
            outside[mine] = hull_distance(goals[mine, :2], corners) > HULL_TOLERANCE
    return outside


def generalisation(evaluation: Any) -> dict[str, Any]:
    """The summary keys of where an :class:`~watchdemo.policies.evaluate.Evaluation` placed its cubes.

    ``success_by_region``: per board and cell with goals in it, its x and y range, goal count and
    success rate; ``n_outside_hull`` and the success rates inside and outside the demos' hull
    (None where no goal falls on that side, or there are no demos).
    """
    goals = np.array([r.goal for r in evaluation.results])
    success = np.array([r.success for r in evaluation.results])
    counts, rates = success_grid(goals, success)
    x_edges, y_edges = region_edges()
    regions = [
        {
            "board": int(board),
            "x": [round(float(x_edges[i]), 3), round(float(x_edges[i + 1]), 3)],
            "y": [round(float(y_edges[j]), 3), round(float(y_edges[j + 1]), 3)],
            "n": int(counts[board, i, j]),
            "success_rate": float(rates[board, i, j]),
        }
        for board, i, j in zip(*np.nonzero(counts))
    ]
    keys: dict[str, Any] = {"success_by_region": regions, "n_outside_hull": None,
                            "success_rate_inside_hull": None, "success_rate_outside_hull": None}
    if evaluation.reference is not None:
        outside = outside_hull(goals, evaluation.reference.goals)
        keys.update(
            n_outside_hull=int(outside.sum()),
            success_rate_inside_hull=float(success[~outside].mean()) if (~outside).any() else None,
            success_rate_outside_hull=float(success[outside].mean()) if outside.any() else None,
        )
    return keys
