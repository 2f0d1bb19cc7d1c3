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
#: How far a goal stays inside the shelf's front edge and in front of the dividers.
GOAL_INSET = 0.01
#: Where a goal (the cube's centre) can rest on a board and be reached through a compartment's
#: open front: depth from just inside the front edge to just in front of the dividers, across
#: between the side walls, and at a board's goal height to within :data:`GOAL_HEIGHT_TOLERANCE`.
GOAL_X = (SHELF_FRONT_X + CUBE_HALF + GOAL_INSET, DIVIDER_FRONT_X - CUBE_HALF - GOAL_INSET)
GOAL_HALF_Y = SHELF_HALF_WIDTH - PANEL_THICKNESS - CUBE_HALF
GOAL_HEIGHT_TOLERANCE = 0.01


def goal_height(board: int) -> float:
    """Height of a goal (cube centre) resting on board ``board`` (0 = lower, 1 = upper)."""
    return BOARD_TOPS[board] + CUBE_HALF


def _grid(ys: tuple[float, ...]) -> np.ndarray:
    """Goals at depth :data:`DEMO_X` and each y of ``ys`` on each board, lower board first."""
    return np.array([[DEMO_X, y, goal_height(b)] for b in range(len(BOARD_TOPS)) for y in ys])


def goal_set(spec: str, seed: int | None = None) -> np.ndarray:
    """Return the goals of a named set, or of a goal file, as an ``(N, 3)`` array.

    Args:
        spec: ``"demo"`` (the six demonstrated goals: three across on each board),
            ``"between"`` (the four goals half-way between neighbouring demo goals),
            ``"uniform:N"`` (N goals drawn uniformly over the reachable shelf region, on a board
            chosen at random for each), or the path of a CSV file of goals (:func:`read_goal_file`).
        seed: seed of the ``uniform:N`` draw; the others ignore it.

    Raises:
        UserError: the spec is none of these, or a file's goal is not on a board.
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
    if spec.lower().endswith(".csv"):
        return read_goal_file(spec)
    raise UserError(f"unknown goal set {spec!r}: use 'demo', 'between', 'uniform:N' or a FILE.csv of goals")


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


def board_of(goal: np.ndarray) -> int | None:
    """The board (0 = lower, 1 = upper) whose goal height ``goal`` is at, or None if it is at neither."""
    heights = np.asarray(BOARD_TOPS) + CUBE_HALF
    board = int(np.argmin(np.abs(heights - goal[2])))
    return board if abs(heights[board] - goal[2]) <= GOAL_HEIGHT_TOLERANCE else None


def where_goals_go() -> str:
    """Where goals can be, in words (for error messages)."""
    heights = " or ".join(f"{goal_height(b):.2f}" for b in range(len(BOARD_TOPS)))
    return (
        f"goals rest on a shelf board: x {GOAL_X[0]:.2f}..{GOAL_X[1]:.2f}, y {-GOAL_HALF_Y:.2f}..{GOAL_HALF_Y:.2f}, "
        f"z {heights} (lower or upper board, within {100 * GOAL_HEIGHT_TOLERANCE:.0f} cm) in metres, env world frame"
    )


def require_on_board(goal: np.ndarray, source: str) -> np.ndarray:
    """``goal`` as a float ``(3,)`` array if it lies in a board's reachable region (:data:`GOAL_X`, ...).

    Raises:
        UserError: it does not; the message says where the boards are. ``source`` names where the
            goal came from (``--goal``, a file's line).
    """
    goal = np.asarray(goal, dtype=float).reshape(3)
    inside = GOAL_X[0] - 1e-9 <= goal[0] <= GOAL_X[1] + 1e-9 and abs(goal[1]) <= GOAL_HALF_Y + 1e-9
    if board_of(goal) is None or not inside:
        shown = ",".join(f"{v:g}" for v in goal)
        raise UserError(f"goal {shown} ({source}) is not on a reachable board: {where_goals_go()}")
    return goal


def read_goal_file(path: str) -> np.ndarray:
    """The goals of a CSV file: one goal ``x,y,z`` (metres) a line; a header line and ``#`` comments are skipped.

    Raises:
        UserError: the file cannot be read, holds no goal, or a line is not a goal on a board.
    """
    try:
        lines = open(path, encoding="utf-8").read().splitlines()
    except (OSError, UnicodeDecodeError) as error:
        raise UserError(f"cannot read goal file {path}: {getattr(error, 'strerror', None) or error}") from None
    goals = []
    for number, line in enumerate(lines, start=1):
        text = line.split("#")[0].strip()
        if not text or (number == 1 and not any(c.isdigit() for c in text)):
            continue  # blank, comment or header
        try:
            goal = parse_goal(text)
        except UserError as error:
            raise UserError(f"{path} line {number}: {error}") from None
        goals.append(require_on_board(goal, f"{path} line {number}"))
    if not goals:
        raise UserError(f"goal file {path} holds no goals: write one x,y,z a line, in metres")
    return np.array(goals)
