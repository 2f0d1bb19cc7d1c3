"""GIFs of a policy placing cubes, rendered offscreen with MuJoCo: all goals in one, or one per goal.

Headless machines need ``MUJOCO_GL=egl`` set before MuJoCo is first imported (the CLI does it).

GIF because Pillow, which matplotlib already needs, writes it: no video codec to install.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from watchdemo.core.errors import UserError
from watchdemo.core.files import atomic_path

#: Episodes shown and frame size of a video.
VIDEO_GOALS = 4
VIDEO_SIZE = (320, 240)


def _episodes(run: Path, goals: np.ndarray, perturb: bool, seed: int, camera: str) -> Iterator[tuple[list[np.ndarray], int]]:
    """The frames of one episode per goal (each reset with ``seed + index``, as ``evaluate`` does)
    and the frame duration (ms, the env's control period)."""
    from watchdemo.envs import make_env
    from watchdemo.policies.runs import load_controller

    width, height = VIDEO_SIZE
    env = make_env(flatten=False, perturb=perturb, render_mode="rgb_array", width=width, height=height, camera=camera)
    controller = load_controller(Path(run), env)
    try:
        for index, goal in enumerate(goals):
            obs, _ = env.reset(seed=seed + index, options={"goal": goal})
            frames = [env.render()]
            for _ in range(env.unwrapped.horizon):
                obs, *_ = env.step(controller(obs))
                frames.append(env.render())
            yield frames, int(1000 * env.unwrapped.dt)
    finally:
        env.close()


def _save_gif(frames: list[np.ndarray], duration_ms: int, out: Path) -> Path:
    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    with atomic_path(out) as partial:
        images[0].save(partial, save_all=True, append_images=images[1:], duration=duration_ms, loop=0)
    return Path(out)


def record_video(
    run: Path, goals: np.ndarray, out: Path, perturb: bool = False, seed: int = 0, camera: str = "scene"
) -> Path:
    """Render one episode per goal (each reset with ``seed + index``) into the GIF ``out``."""
    if Path(out).suffix.lower() != ".gif":
        raise UserError(f"--video {out}: only GIF is written here; give a file name ending in .gif")
    episodes = list(_episodes(run, goals, perturb, seed, camera))
    return _save_gif([frame for frames, _ in episodes for frame in frames], episodes[0][1], out)


def record_videos(
    run: Path, goals: np.ndarray, folder: Path, perturb: bool = False, seed: int = 0, camera: str = "scene"
) -> Path:
    """Render each goal's episode into its own GIF, ``folder/goal_NNN.gif`` (NNN: the goal's index)."""
    from watchdemo.policies.rollouts import make_folder

    folder = make_folder(folder, "video")
    for index, (frames, duration_ms) in enumerate(_episodes(run, goals, perturb, seed, camera)):
        _save_gif(frames, duration_ms, folder / f"goal_{index:03d}.gif")
    return folder
