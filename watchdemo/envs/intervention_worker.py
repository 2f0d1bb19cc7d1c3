"""The intervention task's scripted worker: put the table's cubes in the tray, one after another.

Each control step :meth:`ScriptedWorker.action` looks at the scene as it is and returns the tool
target and the gripper command for that moment; it keeps no plan between steps, so a person can
take over at any moment (stop the arm, carry a cube off, drop it somewhere) and the worker
resumes from whatever they left. Holding a cube, it lifts it, carries it over its slot in the
tray, lowers it and lets go; empty, it goes above the next cube on the table, down, and closes.
A cube in the tray, or one that a person put down on the square, is done: the worker leaves it
(the intervention's point is that it stays there).
"""

from __future__ import annotations

import numpy as np

from watchdemo.envs.intervention import HOME_POSITION, InterventionScene

#: Height of the tool point when carrying or hovering: above the tray's safe height.
CARRY_HEIGHT = 0.11
#: Below this height (``CARRY_HEIGHT`` less this), the tool is "low": it rises before moving across.
LOW_BY = 0.01
#: Horizontal distance to a hover or drop point at which the descent begins, and beyond which a
#: descent already under way gives up and rises again (hysteresis, so it does not dither).
ALIGNED = 0.004
STRAYED = 0.01
#: The gripper closes with the tool point this close to a cube's centre and this slow (m/s);
#: it opens within this distance above the drop height.
GRASP_DISTANCE = 0.004
STILL_SPEED = 0.02
DROP_TOLERANCE = 0.003
#: Drop points in the tray, as offsets from its centre (x, y), one per cube already in the tray.
TRAY_SLOTS = np.array([[-0.045, -0.045], [0.045, 0.045], [-0.045, 0.045], [0.045, -0.045]])


class ScriptedWorker:
    """Put every cube that is on the table (not on the square) in the tray; then wait at home."""

    def action(self, scene: InterventionScene) -> tuple[np.ndarray, bool]:
        """The tool target and gripper command (True: closed) for this control step."""
        if scene.held is not None:
            slot = scene.tray_centre[:2] + TRAY_SLOTS[int(scene.in_tray.sum()) % len(TRAY_SLOTS)]
            drop = np.array([*slot, scene.geometry.floor(slot, holding=True)])
            target = _over_and_down(scene, drop)
            arrived = target[2] == drop[2] and scene.tool_position[2] < drop[2] + DROP_TOLERANCE
            return target, not (arrived and _still(scene))
        pending = self.pending(scene)
        if not pending:
            return HOME_POSITION.copy(), False
        cube = scene.cube_positions[pending[0]]
        target = _over_and_down(scene, cube)
        close = np.linalg.norm(scene.tool_position - cube) < GRASP_DISTANCE and _still(scene)
        return target, bool(close)

    def done(self, scene: InterventionScene) -> bool:
        """Whether every cube is in the tray or on the square, and the gripper empty."""
        return scene.held is None and not self.pending(scene)

    @staticmethod
    def pending(scene: InterventionScene) -> list[int]:
        """Indices of the cubes still to move: neither held, in the tray nor on the square, first index first."""
        left = ~(scene.in_tray | scene.on_square)
        if scene.held is not None:
            left[scene.held] = False
        return [int(i) for i in np.flatnonzero(left)]


def _over_and_down(scene: InterventionScene, point: np.ndarray) -> np.ndarray:
    """The target that takes the tool to ``point`` from above: rise on the spot, across at carry height, down."""
    tool = scene.tool_position
    offset = float(np.linalg.norm(tool[:2] - point[:2]))
    low = tool[2] < CARRY_HEIGHT - LOW_BY
    if low and offset > STRAYED:
        return np.array([tool[0], tool[1], CARRY_HEIGHT])
    if not low and offset > ALIGNED:
        return np.array([point[0], point[1], CARRY_HEIGHT])
    return np.asarray(point, dtype=float).copy()


def _still(scene: InterventionScene) -> bool:
    return float(np.linalg.norm(scene.tool_velocity)) < STILL_SPEED
