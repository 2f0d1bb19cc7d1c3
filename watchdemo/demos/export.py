"""Demonstrations and rollouts in the dataset formats people use: Minari and LeRobot (v2.1).

Both take the same :class:`Episode` records: the env's Dict observations (``horizon + 1`` of them),
the actions, whether the episode placed its cube. Rewards are the env's dense reward recomputed
from the observations (minus the cube's distance to the goal after each step), so demos built
without rewards export the same way as rollouts.

* Minari (Farama's standard for Gymnasium datasets): :func:`export_minari` writes a dataset with
  ``minari.create_dataset_from_buffers`` under the folder given (as ``MINARI_DATASETS_PATH``), with
  the env's spec (``watchdemo/ShelfPlace-v0``) and its Dict observation space, so
  ``minari.load_dataset(ID)`` reads it back and ``recover_environment()`` remakes the env.
  Episodes never terminate; the last step is a truncation (the env's fixed horizon).
* LeRobot: the ``lerobot`` package cannot be installed beside our pins (it needs torch < 2.11 and
  gymnasium 1.x), so :func:`export_lerobot` writes its v2.1 layout itself with pyarrow: one parquet
  file per episode under ``data/chunk-000/`` (``observation.state``: the flattened observation,
  named column by column; ``action``; ``next.reward``, ``next.done``, ``next.success``;
  ``timestamp``, ``frame_index``, ``episode_index``, ``index``, ``task_index``) and ``meta/``
  (``info.json``, ``episodes.jsonl``, ``tasks.jsonl``, ``episodes_stats.jsonl``). A frame is an
  observation and the action taken from it, so an episode's final observation is not a frame.
  It reads back with ``datasets.load_dataset("parquet", ...)``, as ``LeRobotDataset`` does.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from watchdemo.core.errors import UserError
from watchdemo.core.files import atomic_write_json, atomic_write_text
from watchdemo.envs.observation import flat_names, join_flat, split_flat

ENV_ID = "watchdemo/ShelfPlace-v0"
#: The formats :func:`export` writes.
FORMATS = ("minari", "lerobot")
LEROBOT_VERSION = "v2.1"
LEROBOT_DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
LEROBOT_CHUNK_SIZE = 1000
TASK = "place the cube on the shelf at the goal"
ACTION_NAMES = ("vx", "vy", "vz", "release")


@dataclasses.dataclass(frozen=True)
class Episode:
    """One episode to export.

    Attributes:
        obs: the env's Dict observations, each part ``(T + 1, size)``.
        acts: ``(T, 4)`` actions.
        success: whether it placed the cube.
    """

    obs: dict[str, np.ndarray]
    acts: np.ndarray
    success: bool

    @classmethod
    def from_flat(cls, flat_obs: np.ndarray, acts: np.ndarray, success: bool) -> Episode:
        """An episode from flattened observations ``(T + 1, 17)`` (as demos hold them)."""
        return cls(split_flat(np.asarray(flat_obs, dtype=np.float32)), np.asarray(acts, dtype=np.float32), bool(success))

    @property
    def rewards(self) -> np.ndarray:
        """``(T,)`` the env's dense reward after each step: minus the cube's distance to the goal."""
        return -np.linalg.norm(self.obs["achieved_goal"][1:] - self.obs["desired_goal"][1:], axis=1).astype(np.float32)


@contextlib.contextmanager
def _minari_root(folder: Path) -> Iterator[None]:
    """Minari keeps datasets under ``MINARI_DATASETS_PATH``: point it at ``folder`` for a while."""
    before = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(folder)
    try:
        yield
    finally:
        if before is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = before


def export_minari(episodes: list[Episode], out: Path, dataset_id: str, description: str) -> Path:
    """Write ``episodes`` as Minari dataset ``dataset_id`` under folder ``out``; return the dataset's folder.

    Raises:
        UserError: a dataset of that id is already there.
    """
    import warnings

    import minari
    from minari.data_collector import EpisodeBuffer

    import watchdemo.envs  # noqa: F401  (registers the env, whose spec the dataset records)

    buffers = []
    for number, episode in enumerate(episodes):
        steps = len(episode.acts)
        buffers.append(EpisodeBuffer(
            id=number,
            observations={key: np.asarray(value, dtype=np.float32) for key, value in episode.obs.items()},
            actions=np.asarray(episode.acts, dtype=np.float32),
            rewards=list(episode.rewards),
            terminations=[False] * steps,
            truncations=[False] * (steps - 1) + [True],
            # (T + 1, 1), not (T + 1,): Minari's Arrow storage cannot read back one scalar per step.
            infos={"success": np.array([[False]] * steps + [[episode.success]])},
        ))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with _minari_root(out), warnings.catch_warnings():
        warnings.filterwarnings("ignore", "`(code_permalink|author|author_email)` is set to None", UserWarning)
        try:
            minari.create_dataset_from_buffers(
                dataset_id, buffers, env=ENV_ID, eval_env=ENV_ID, algorithm_name="watchdemo", description=description,
                data_format="arrow",
            )
        except ValueError as error:
            raise UserError(f"cannot write Minari dataset {dataset_id} into {out}: {error}") from None
    return out / dataset_id


def _lerobot_frames(episode: Episode, index: int, first_frame: int, fps: float) -> dict[str, Any]:
    """The columns of one episode's LeRobot frames."""
    steps = len(episode.acts)
    state = join_flat({key: value[:steps] for key, value in episode.obs.items()}).astype(np.float32)
    done = np.arange(steps) == steps - 1
    return {
        "observation.state": state,
        "action": np.asarray(episode.acts, dtype=np.float32),
        "next.reward": episode.rewards,
        "next.done": done,
        "next.success": done & episode.success,
        "timestamp": (np.arange(steps) / fps).astype(np.float32),
        "frame_index": np.arange(steps, dtype=np.int64),
        "episode_index": np.full(steps, index, dtype=np.int64),
        "index": np.arange(first_frame, first_frame + steps, dtype=np.int64),
        "task_index": np.zeros(steps, dtype=np.int64),
    }


def _stats(values: np.ndarray) -> dict[str, list]:
    """LeRobot's per-feature statistics of ``(frames, ...)`` values."""
    values = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    return {"min": values.min(axis=0).tolist(), "max": values.max(axis=0).tolist(),
            "mean": values.mean(axis=0).tolist(), "std": values.std(axis=0).tolist(), "count": [len(values)]}


def _features(state_size: int) -> dict[str, dict[str, Any]]:
    scalar = {"shape": [1], "names": None}
    return {
        "observation.state": {"dtype": "float32", "shape": [state_size], "names": list(flat_names())},
        "action": {"dtype": "float32", "shape": [len(ACTION_NAMES)], "names": list(ACTION_NAMES)},
        "next.reward": {"dtype": "float32", **scalar},
        "next.done": {"dtype": "bool", **scalar},
        "next.success": {"dtype": "bool", **scalar},
        "timestamp": {"dtype": "float32", **scalar},
        "frame_index": {"dtype": "int64", **scalar},
        "episode_index": {"dtype": "int64", **scalar},
        "index": {"dtype": "int64", **scalar},
        "task_index": {"dtype": "int64", **scalar},
    }


def export_lerobot(episodes: list[Episode], out: Path, fps: float, robot_type: str = "watchdemo-shelf-arm") -> Path:
    """Write ``episodes`` in the LeRobot v2.1 layout into folder ``out`` (see the module docstring); return it.

    Raises:
        UserError: ``out`` already holds a LeRobot dataset.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(out)
    if (out / "meta" / "info.json").exists():
        raise UserError(f"{out} already holds a LeRobot dataset: choose another --out")
    (out / "meta").mkdir(parents=True, exist_ok=True)
    episode_lines, stats_lines, frames = [], [], 0
    for index, episode in enumerate(episodes):
        columns = _lerobot_frames(episode, index, frames, fps)
        table = pa.table({
            key: pa.array(list(value)) if value.ndim > 1 else pa.array(value) for key, value in columns.items()
        })
        path = out / LEROBOT_DATA_PATH.format(episode_chunk=index // LEROBOT_CHUNK_SIZE, episode_index=index)
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, path)
        steps = len(episode.acts)
        frames += steps
        episode_lines.append({"episode_index": index, "tasks": [TASK], "length": steps})
        stats_lines.append({"episode_index": index, "stats": {key: _stats(value) for key, value in columns.items()}})
    info = {
        "codebase_version": LEROBOT_VERSION,
        "robot_type": robot_type,
        "total_episodes": len(episodes),
        "total_frames": frames,
        "total_tasks": 1,
        "total_videos": 0,
        "total_chunks": (len(episodes) - 1) // LEROBOT_CHUNK_SIZE + 1,
        "chunks_size": LEROBOT_CHUNK_SIZE,
        "fps": fps,
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": LEROBOT_DATA_PATH,
        "video_path": None,
        "features": _features(len(flat_names())),
    }
    for name, lines in (("episodes", episode_lines), ("episodes_stats", stats_lines),
                        ("tasks", [{"task_index": 0, "task": TASK}])):
        atomic_write_text(out / "meta" / f"{name}.jsonl", "".join(json.dumps(line) + "\n" for line in lines))
    # Last: it is what marks the folder as holding a dataset, so an export cut short can be run again.
    atomic_write_json(out / "meta" / "info.json", info, indent=4)
    return out


def export(episodes: list[Episode], fmt: str, out: Path, name: str, fps: float, description: str) -> Path:
    """Write ``episodes`` in format ``fmt`` (``minari`` or ``lerobot``) into ``out``; ``name`` names a Minari dataset.

    Raises:
        UserError: an unknown format, no episodes, or a dataset already there.
    """
    if fmt not in FORMATS:
        raise UserError(f"unknown export format {fmt!r}: use {' or '.join(FORMATS)}")
    if not episodes:
        raise UserError("no episodes to export")
    if fmt == "minari":
        return export_minari(episodes, out, f"watchdemo/shelf-place/{name}-v0", description)
    return export_lerobot(episodes, out, fps)
