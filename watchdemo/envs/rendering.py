"""Pictures of the shelf-placement scene: one frame, optionally with the tool's path drawn in."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np

#: Colour of drawn paths (RGBA) and the radius of their dots, metres.
PATH_RGBA = np.array([0.9, 0.15, 0.1, 0.9], dtype=np.float32)
PATH_DOT_RADIUS = 0.006


def render_frame(
    env: gym.Env,
    path: np.ndarray | None = None,
    camera: str = "scene",
    width: int = 960,
    height: int = 720,
) -> np.ndarray:
    """Render ``env``'s current state as an RGB image ``(height, width, 3)``, uint8.

    Args:
        env: a ShelfPlace env (any wrapping).
        path: ``(T, 3)`` world points drawn as a dotted line (e.g. a trajectory's ``tool_path``).
        camera: the model camera to render from: ``scene`` (from the right, behind the robot) or ``left``.
        width: image width in pixels (at most 960, the model's offscreen buffer).
        height: image height in pixels (at most 720).
    """
    base = env.unwrapped
    with mujoco.Renderer(base.model, height, width) as renderer:
        renderer.update_scene(base.data, camera=camera)
        scene = renderer.scene
        for point in [] if path is None else np.asarray(path, dtype=float):
            if scene.ngeom >= scene.maxgeom:
                break
            mujoco.mjv_initGeom(
                scene.geoms[scene.ngeom],
                mujoco.mjtGeom.mjGEOM_SPHERE,
                np.full(3, PATH_DOT_RADIUS),
                point,
                np.eye(3).ravel(),
                PATH_RGBA,
            )
            scene.ngeom += 1
        return renderer.render()
