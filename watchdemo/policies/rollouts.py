"""What ``watchdemo eval --out DIR`` writes: every episode as a table and as a Foxglove recording, and the summary.

* ``trajectories.csv``: one row per goal and step (``goal_index`` first, then :data:`CSV_COLUMNS`):
  the goal, the tool's and the cube's positions, the action taken from that step (empty on the
  last step, after which none is taken), whether the cube is let go by then, and the episode's
  outcome (release step, success, placement error, collision) repeated on each of its rows.
* ``trajectories.mcap``: the same episodes one after another, each step a ``foxglove.SceneUpdate``
  on :data:`TOPIC_SCENE` (:mod:`watchdemo.policies.scene`) at the env's control rate, with a
  pause of :data:`GAP_STEPS` steps between episodes, and each episode's outcome as JSON on
  :data:`TOPIC_EPISODES` at its start; written with the sessions' MCAP writer, so its
  metadata (run, goals, setting) is in the ``session`` record.
* ``summary.json``: the summary ``eval --json`` prints, and each goal's figures.
* with ``--export minari`` or ``lerobot``, the episodes as that dataset in ``DIR/minari`` or
  ``DIR/lerobot`` (:mod:`watchdemo.demos.export`).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from watchdemo.core.errors import UserError
from watchdemo.core.files import atomic_path, atomic_write_json
from watchdemo.envs.observation import observation_slice

TRAJECTORIES_CSV = "trajectories.csv"
TRAJECTORIES_MCAP = "trajectories.mcap"
SUMMARY_JSON = "summary.json"
TOPIC_SCENE = "/eval/scene"
TOPIC_EPISODES = "/eval/episodes"
#: Steps of pause between two episodes in the MCAP file.
GAP_STEPS = 5
#: The CSV's columns after ``goal_index``.
CSV_COLUMNS = (
    "step", "t_s", "goal_x", "goal_y", "goal_z", "tool_x", "tool_y", "tool_z", "cube_x", "cube_y", "cube_z",
    "action_vx", "action_vy", "action_vz", "action_release", "released",
    "release_step", "success", "placement_error_m", "collision",
)
EPISODE_SCHEMA_NAME = "watchdemo.EvalEpisode"
EPISODE_SCHEMA: dict[str, Any] = {
    "title": EPISODE_SCHEMA_NAME,
    "description": "The outcome of one evaluation episode.",
    "type": "object",
    "properties": {
        "goal_index": {"type": "integer"},
        "goal": {"type": "array", "items": {"type": "number"}, "description": "metres, env world frame"},
        "success": {"type": "boolean"},
        "placement_error_m": {"type": "number"},
        "collision": {"type": "boolean"},
        "release_step": {"type": ["integer", "null"]},
    },
}
_RELEASED = observation_slice("released")


def make_folder(folder: Path, what: str) -> Path:
    """Create ``folder`` (and its parents) for ``what``.

    Raises:
        UserError: it cannot be made.
    """
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UserError(f"cannot make {what} folder {folder}: {error.strerror or error}") from None
    return Path(folder)


def outcome(index: int, result: Any) -> dict[str, Any]:
    """One goal's outcome and figures as a JSON-able dict (distances in metres)."""
    return {
        "goal_index": index,
        "goal": [float(v) for v in result.goal],
        "success": result.success,
        "placement_error_m": result.placement_error,
        "collision": result.collision,
        "release_step": result.release_step,
        "path_length_m": result.path_length,
        "jerk": result.jerk,
        "dtw_virtual_m": result.dtw_virtual,
        "dtw_demos_m": result.dtw_demos,
    }


def write_csv(evaluation: Any, path: Path) -> Path:
    """Write every episode of ``evaluation``, one row per goal and step, to the CSV file ``path``."""
    with atomic_path(path) as partial, open(partial, "w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(("goal_index", *CSV_COLUMNS))
        for index, result in enumerate(evaluation.results):
            episode = result.episode
            released = episode.obs["observation"][:, _RELEASED][:, 0] > 0.5
            tail = ("" if result.release_step is None else result.release_step, int(result.success),
                    f"{result.placement_error:.6f}", int(result.collision))
            for step, (tool, cube) in enumerate(zip(episode.tool_path, episode.obs["achieved_goal"])):
                action = [f"{v:.6f}" for v in episode.acts[step]] if step < len(episode.acts) else [""] * 4
                writer.writerow((
                    index, step, f"{step * evaluation.dt:.3f}", *(f"{v:.6f}" for v in result.goal),
                    *(f"{v:.6f}" for v in tool), *(f"{v:.6f}" for v in cube),
                    *action, int(released[step]), *tail,
                ))
    return Path(path)


def write_mcap(evaluation: Any, path: Path) -> Path:
    """Write every episode of ``evaluation`` as Foxglove SceneUpdates (and outcomes) to the MCAP file ``path``."""
    from watchdemo.policies.scene import episode_scenes
    from watchdemo.record.session_io import SessionWriter

    metadata = {"kind": "watchdemo evaluation", "run": evaluation.run, "algo": evaluation.algo,
                "goals": evaluation.goals, "perturb": evaluation.perturb, "n_goals": len(evaluation.results),
                "dt_s": evaluation.dt}
    count = len(evaluation.results)
    with atomic_path(path) as partial, SessionWriter(partial, metadata) as writer:
        start_ns = 0
        for index, result in enumerate(evaluation.results):
            summary = {key: value for key, value in outcome(index, result).items() if key in EPISODE_SCHEMA["properties"]}
            writer.write_json(TOPIC_EPISODES, EPISODE_SCHEMA_NAME, EPISODE_SCHEMA, start_ns, summary)
            for t_ns, scene in episode_scenes(index, count, result, start_ns, evaluation.dt):
                writer.write_protobuf(TOPIC_SCENE, t_ns, scene)
            start_ns += round((len(result.episode.tool_path) + GAP_STEPS) * evaluation.dt * 1e9)
    return Path(path)


def write_rollouts(evaluation: Any, folder: Path) -> list[Path]:
    """Write ``trajectories.csv``, ``trajectories.mcap`` and ``summary.json`` into ``folder``; return their paths."""
    folder = make_folder(folder, "--out")
    summary = {**evaluation.summary(), "episodes": [outcome(i, r) for i, r in enumerate(evaluation.results)]}
    atomic_write_json(folder / SUMMARY_JSON, summary, indent=1)
    return [write_csv(evaluation, folder / TRAJECTORIES_CSV), write_mcap(evaluation, folder / TRAJECTORIES_MCAP),
            folder / SUMMARY_JSON]


def export_rollouts(evaluation: Any, fmt: str, folder: Path) -> Path:
    """Write the evaluation's episodes as a ``minari`` or ``lerobot`` dataset into ``folder/FORMAT``; return where."""
    from watchdemo.demos.export import Episode, export

    episodes = [Episode(r.episode.obs, r.episode.acts, r.success) for r in evaluation.results]
    description = f"watchdemo eval of {evaluation.run} on {evaluation.goals}{' (perturbed)' if evaluation.perturb else ''}"
    return export(episodes, fmt, Path(folder) / fmt, "eval", 1.0 / evaluation.dt, description)
