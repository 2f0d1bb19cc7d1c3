"""A GIF of a policy placing cubes, rendered offscreen with MuJoCo.

Headless machines need ``MUJOCO_GL=egl`` set before MuJoCo is first imported (the CLI does it).

GIF because Pillow, which matplotlib already needs, writes it: no video codec to install.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from watchdemo.core.errors import UserError
from watchdemo.core.files import atomic_path

#: Episodes shown and frame size of a video.
VIDEO_GOALS = 4
VIDEO_SIZE = (320, 240)


def record_video(
    run: Path, goals: np.ndarray, out: Path, perturb: bool = False, seed: int = 0, camera: str = "scene"
) -> Path:
    """Render one episode per goal (each reset with ``seed + index``) into the GIF ``out``."""
    if Path(out).suffix.lower() != ".gif":
        raise UserError(f"--video {out}: only GIF is written here; give a file name ending in .gif")
    from PIL import Image

    from watchdemo.envs import make_env
    from watchdemo.policies.runs import load_controller

    width, height = VIDEO_SIZE
    env = make_env(flatten=False, perturb=perturb, render_mode="rgb_array", width=width, height=height, camera=camera)
    controller = load_controller(Path(run), env)
    frames = []
    for index, goal in enumerate(goals):
        obs, _ = env.reset(seed=seed + index, options={"goal": goal})
        frames.append(env.render())
        for _ in range(env.unwrapped.horizon):
            obs, *_ = env.step(controller(obs))
            frames.append(env.render())
    env.close()
    images = [Image.fromarray(frame) for frame in frames]
    duration_ms = int(1000 * env.unwrapped.dt)
    with atomic_path(out) as partial:
        images[0].save(partial, save_all=True, append_images=images[1:], duration=duration_ms, loop=0)
    return Path(out)
