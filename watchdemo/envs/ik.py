"""Damped least-squares inverse kinematics for a MuJoCo site.

The env turns each end-effector velocity command into a tool-point target and asks this solver
for the arm's joint positions that put the tool there with a fixed orientation. The solver works on
its own scratch ``MjData``, so it never disturbs the simulation it serves.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np


def orientation_error(current: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Small-angle rotation vector (world frame) that turns rotation matrix ``current`` towards ``target``."""
    return 0.5 * np.cross(current.T, target.T).sum(axis=0)


class DampedLeastSquaresIK:
    """Joint positions that place a site at a position with a given orientation.

    Each iteration takes the step ``dq = J^T (J J^T + damping^2 I)^-1 e`` on the 6-D pose error
    ``e`` (position, then rotation), which stays well-behaved near singularities, and clips the
    joints to their ranges.

    Args:
        model: the MuJoCo model.
        site: name of the site to place (the tool point).
        joints: names of the hinge joints the solver may move, in the order of ``q``.
        damping: the damping factor; larger is steadier but slower to converge.
    """

    def __init__(
        self, model: mujoco.MjModel, site: str, joints: Sequence[str], damping: float = 0.02
    ) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.site_id = model.site(site).id
        self.qpos_index = np.array([model.jnt_qposadr[model.joint(j).id] for j in joints])
        self.dof_index = np.array([model.jnt_dofadr[model.joint(j).id] for j in joints])
        self.lower = model.jnt_range[[model.joint(j).id for j in joints], 0]
        self.upper = model.jnt_range[[model.joint(j).id for j in joints], 1]
        self.damping_sq = damping**2
        self._jac_pos = np.zeros((3, model.nv))
        self._jac_rot = np.zeros((3, model.nv))

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Site position ``(3,)`` and rotation matrix ``(3, 3)`` at joint positions ``q``."""
        self.data.qpos[self.qpos_index] = q
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self.site_id].copy(), self.data.site_xmat[self.site_id].reshape(3, 3).copy()

    def solve(
        self,
        q_init: np.ndarray,
        position: np.ndarray,
        rotation: np.ndarray,
        iterations: int = 2,
        tolerance: float = 1e-5,
    ) -> tuple[np.ndarray, float]:
        """Return joint positions near ``q_init`` reaching the target, and the remaining position error (m).

        Args:
            q_init: starting joint positions (the previous solution: targets move a little per call).
            position: target site position, world frame.
            rotation: target site rotation matrix, world frame.
            iterations: most iterations to take.
            tolerance: stop once the pose error's norm is below this.
        """
        q = np.array(q_init, dtype=float)
        data = self.data
        for _ in range(iterations):
            data.qpos[self.qpos_index] = q
            mujoco.mj_kinematics(self.model, data)
            mujoco.mj_comPos(self.model, data)
            error = np.concatenate(
                [
                    position - data.site_xpos[self.site_id],
                    orientation_error(data.site_xmat[self.site_id].reshape(3, 3), rotation),
                ]
            )
            if np.linalg.norm(error) < tolerance:
                break
            mujoco.mj_jacSite(self.model, data, self._jac_pos, self._jac_rot, self.site_id)
            jac = np.vstack([self._jac_pos[:, self.dof_index], self._jac_rot[:, self.dof_index]])
            step = jac.T @ np.linalg.solve(jac @ jac.T + self.damping_sq * np.eye(6), error)
            q = np.clip(q + step, self.lower, self.upper)
        reached, _ = self.forward(q)
        return q, float(np.linalg.norm(position - reached))
