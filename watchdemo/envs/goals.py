"""Shelf geometry and the named goal sets of the shelf-placement task.

Everything is in the env world frame: robot base at the origin, z up, x towards the shelf, table
top at z = 0, metres. A goal is the position of the cube's centre when it rests on a board, so its
height is a board's top plus half the cube. This module imports numpy only: the virtual watch and
the demo tools use it without loading MuJoCo.

The shelf is a bookcase standing on the table: a solid plinth, two boards, a top, two side walls,
a back wall and two dividers that split the back of each level into three compartments across.
The dividers stop short of the front (at :data:`DIVIDER_FRONT_X`), so the goals between the
demonstrated ones (the ``between`` set, as the paper's green targets) can still be reached.
"""

from __future__ import annotations

import numpy as np

from watchdemo.core.errors import UserError

#: Edge length of the cube, metres.
CUBE_SIZE = 0.04
#: Half the cube's edge: a goal's height above the board top it rests on.
CUBE_HALF = CUBE_SIZE / 2

#: x of the shelf's front face and its back face.
SHELF_FRONT_X = 0.40
SHELF_BACK_X = 0.62
#: The shelf spans y in [-SHELF_HALF_WIDTH, SHELF_HALF_WIDTH] (outer faces of the side walls).
SHELF_HALF_WIDTH = 0.25
#: Thickness of the side walls, boards, top and back wall.
PANEL_THICKNESS = 0.02
#: Heights of the two boards' top faces (the surfaces goals rest on), lowest first.
BOARD_TOPS = (0.15, 0.40)
#: Height of the underside of the shelf's top panel.
TOP_UNDERSIDE_Z = 0.62
#: y of the two dividers' mid-planes, their thickness and the x where they begin.
DIVIDER_Y = (-0.075, 0.075)
DIVIDER_THICKNESS = 0.016
DIVIDER_FRONT_X = 0.53

#: Where the cube (held by the gripper) starts: in front of and below the shelf, to the left.
START_POSITION = np.array([0.32, 0.25, 0.08])

#: Depth and the three across-positions of the demonstrated goals.
DEMO_X = 0.47
DEMO_Y = (-0.15, 0.0, 0.15)
#: Across-positions of the goals between the demonstrated ones.
BETWEEN_Y = (-0.075, 0.075)
#: Region that ``uniform:N`` goals are drawn from (x and y ranges, on either board).
UNIFORM_X = (0.44, 0.50)
UNIFORM_Y = (-0.18, 0.18)


def goal_height(board: int) -> float:
    """Height of a goal (cube centre) resting on board ``board`` (0 = lower, 1 = upper)."""
    return BOARD_TOPS[board] + CUBE_HALF


def _grid(ys: tuple[float, ...]) -> np.ndarray:
    """Goals at depth :data:`DEMO_X` and each y of ``ys`` on each board, lower board first."""
    return np.array([[DEMO_X, y, goal_height(b)] for b in range(len(BOARD_TOPS)) for y in ys])


def goal_set(spec: str, seed: int | None = None) -> np.ndarray:
    """Return the goals of a named set as an ``(N, 3)`` array.

    Args:
        spec: ``"demo"`` (the six demonstrated goals: three across on each board),
            ``"between"`` (the four goals half-way between neighbouring demo goals), or
            ``"uniform:N"`` (N goals drawn uniformly over the reachable shelf region, on a board
            chosen at random for each).
        seed: seed of the ``uniform:N`` draw; the named sets ignore it.

    Raises:
        UserError: the spec is none of these.
    """
    if spec == "demo":
        return _grid(DEMO_Y)
    if spec == "between":
        return _grid(BETWEEN_Y)
    if spec.startswith("uniform:"):
        count_text = spec.partition(":")[2]
        if not count_text.isdigit() or int(count_text) < 1:
            raise UserError(f"goal set {spec!r}: N in 'uniform:N' must be a positive integer")
        rng = np.random.default_rng(seed)
        count = int(count_text)
        boards = rng.integers(len(BOARD_TOPS), size=count)
        return np.column_stack(
            [
                rng.uniform(*UNIFORM_X, size=count),
                rng.uniform(*UNIFORM_Y, size=count),
                np.asarray(BOARD_TOPS)[boards] + CUBE_HALF,
            ]
        )
    raise UserError(f"unknown goal set {spec!r}: use 'demo', 'between' or 'uniform:N'")


def parse_goal(text: str) -> np.ndarray:
    """Parse ``"X,Y,Z"`` (metres, env world frame) into a ``(3,)`` array.

    Raises:
        UserError: the text is not three comma-separated finite numbers.
    """
    parts = text.split(",")
    try:
        values = np.array([float(part) for part in parts])
    except ValueError:
        values = np.array([])
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise UserError(f"goal {text!r}: give three comma-separated numbers in metres, e.g. 0.47,0,0.17")
    return values
