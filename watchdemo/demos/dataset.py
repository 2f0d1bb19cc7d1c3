"""The demonstration set: recorded sessions in, ``imitation`` trajectories and a manifest out.

:func:`build_demos` runs the whole stage for each session: read it, calibrate, find the demos
(:mod:`~watchdemo.demos.segment`), estimate the wrist path of each with the pose model (batched,
with MC dropout for its spread; the model's window reaches back before the demo, so its memory is
filled when the demo starts), retarget it into the env (:mod:`~watchdemo.demos.retarget`) and
replay it there (:mod:`~watchdemo.demos.replay`). The result is a :class:`DemoSet`; on disk it is a
folder with

- ``trajectories/``: the replayed episodes, :func:`imitation.data.serialize.save` format, with the
  env's flattened observations (layout named in the manifest);
- ``demos.json``: the manifest, per demo its goal, source session and rows, wrist path in the
  world frame, retargeted path, corrections, replay outcome and (with ground truth) wrist error;
- ``demos.png``: the demos on the shelf in 3-D.

Each is written atomically (:mod:`watchdemo.core.files`), the manifest last with the digest of the
trajectories beside it. :func:`load_demos` reads such a folder back, checks that its files belong
together, and never decodes the trajectories' jsonpickled ``infos`` (decoding can run code).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from watchdemo.core.errors import UserError, one_line
from watchdemo.core.files import atomic_path, atomic_write_json, read_json, recover
from watchdemo.demos import segment
from watchdemo.demos.retarget import EnvTiming, retarget
from watchdemo.envs.observation import flat_names
from watchdemo.record import protocol

MANIFEST = "demos.json"
#: Key of the manifest that holds :func:`trajectories_digest` of the trajectories beside it.
DIGEST = "trajectories_sha256"
TRAJECTORIES = "trajectories"
PLOT = "demos.png"
FORMAT = "watchdemo-demos-1"
#: Flattened observation layout of the env, by column (written into ``demos.json``).
OBSERVATION_LAYOUT = flat_names()
#: Seed of the MC-dropout masks, so that building is repeatable.
MC_SEED = 0
#: Demos whose wrist samples are multimodal more often than this are flagged.
MULTIMODAL_WARN_FRACTION = 0.2


@dataclasses.dataclass
class DemoSet:
    """Demonstrations ready for the learners.

    Attributes:
        trajectories: one replayed episode per demo (``TrajectoryWithRew``), in manifest order.
        manifest: the ``demos.json`` contents: ``demos`` (one dict per demo), ``env``,
            ``observation_layout``, ``sessions``, ``notes``.
    """

    trajectories: list[Any]
    manifest: dict[str, Any]

    @property
    def demos(self) -> list[dict[str, Any]]:
        """The per-demo records of the manifest."""
        return self.manifest["demos"]

    @property
    def goals(self) -> np.ndarray:
        """``(N, 3)`` the goal of each demo."""
        return np.array([d["goal"] for d in self.demos], dtype=float).reshape(-1, 3)

    def successful(self) -> list[Any]:
        """The trajectories whose replay placed the cube (what learners should imitate)."""
        return [t for t, d in zip(self.trajectories, self.demos) if d["replay_success"]]

    def summary(self) -> dict[str, Any]:
        """The figures ``demos build`` prints last, as one JSON-able dict."""
        result: dict[str, Any] = {
            "demos": len(self.demos),
            "replay_success": sum(bool(d["replay_success"]) for d in self.demos),
        }
        for key in ("wrist_error_cm", "pose_wrist_error_cm"):
            errors = [d[key] for d in self.demos if d.get(key) is not None]
            if errors:
                result[key] = round(float(np.mean(errors)), 2)
        result["goals"] = [[round(v, 4) for v in g] for g in self.goals.tolist()]
        sessions = self.manifest.get("sessions", [])
        result["lost_seconds"] = round(sum(s.get("lost_seconds", 0.0) for s in sessions), 3)
        result["lost_messages"] = int(sum(s.get("lost_messages", 0) for s in sessions))
        return result


def build_demos(
    session_paths: Sequence[str | os.PathLike],
    out_dir: str | os.PathLike | None,
    truth_paths: Sequence[str | os.PathLike] | None = None,
    *,
    predictor: Any = None,
    env_kwargs: dict[str, Any] | None = None,
    mc_samples: int | None = None,
    arm_lengths_m: tuple[float | None, float | None] = (None, None),
    progress: bool = False,
    plot: bool = True,
) -> DemoSet:
    """Turn recorded sessions into replayed demonstrations (see the module docstring).

    Args:
        session_paths: MCAP session files.
        out_dir: folder to write the set to (created), or None to only return it.
        truth_paths: the virtual watch's ground truth ``.npz`` for each session (or None for
            none); the wrist paths are then compared with the truth.
        predictor: a :class:`~watchdemo.pose.inference.PosePredictor`; default: the shipped model.
        env_kwargs: arguments of :func:`watchdemo.envs.make_env` for the replay env (its horizon,
            control rate and speed must match the learners' env).
        mc_samples: MC-dropout samples per datagram (default: the pose stage's offline default).
        arm_lengths_m: upper and lower arm length, over the session metadata's (None: the
            metadata's, else the pose stage's adult averages, with a note; see
            :func:`watchdemo.pose.run.arm_lengths`).
        progress: show a progress bar over the demos.
        plot: write ``demos.png``.

    Raises:
        UserError: a session is unreadable, uncalibrated, from the wrong arm, or holds no demos.
    """
    from tqdm.auto import tqdm

    from watchdemo.demos.replay import replay
    from watchdemo.envs import make_env
    from watchdemo.envs.goals import START_POSITION
    from watchdemo.pose.inference import OFFLINE_MC_SAMPLES, PosePredictor

    if not session_paths:
        raise UserError("no session files given")
    truth_list = list(truth_paths) if truth_paths is not None else [None] * len(session_paths)
    if len(truth_list) != len(session_paths):
        raise UserError(f"got {len(truth_list)} truth files for {len(session_paths)} sessions: give one per session")
    truths = [None if path is None else _Truth.load(path) for path in truth_list]  # a bad one fails before the work
    predictor = predictor or PosePredictor.load()
    mc_samples = OFFLINE_MC_SAMPLES if mc_samples is None else mc_samples
    env_kwargs = {"goals": "demo", **(env_kwargs or {})}
    env = make_env(flatten=True, **env_kwargs)
    timing = EnvTiming.of(env)

    trajectories: list[Any] = []
    records: list[dict[str, Any]] = []
    notes: list[str] = []
    sessions: list[dict[str, Any]] = []
    for path, truth_path, truth in zip(session_paths, truth_list, truths):
        found = _session_demos(Path(path), predictor, mc_samples, arm_lengths_m, timing, START_POSITION)
        notes += [f"{Path(path).name}: {note}" for note in found.notes]
        sessions.append({"path": str(path), "truth": None if truth_path is None else str(truth_path), **found.info})
        for found_demo in tqdm(found.demos, desc=f"replaying {Path(path).name}", disable=not progress, leave=False):
            demo = found_demo.record
            result = replay(env, found_demo.path, np.asarray(demo["goal"]))
            if truth is not None:
                demo.update(
                    truth.compare(found_demo.clock_s, np.asarray(demo["demo_wrist_world"]), np.asarray(demo["wrist_world"]))
                )
            demo.update(
                index=len(records),
                replay_success=result.success,
                placement_error_m=round(result.placement_error_m, 5),
                collision=result.collision,
                tracking_error_m=round(result.tracking_error_m, 4),
                tool_path_world=np.round(result.tool_path, 4).tolist(),
            )
            records.append(demo)
            trajectories.append(result.trajectory)
    env.close()
    if not records:
        raise UserError(
            "no demonstrations found in " + ", ".join(str(p) for p in session_paths)
            + "".join(f"; {note}" for note in notes)
            + " (check that the watch was on the left wrist, the session's placement is right, and the person "
            "rested at the start between placements)"
        )
    manifest = {
        "format": FORMAT,
        "env": {"id": "watchdemo/ShelfPlace-v0", **env_kwargs, "horizon": timing.horizon, "dt": timing.period_s},
        "observation_layout": list(OBSERVATION_LAYOUT),
        "sessions": sessions,
        "notes": notes,
        "demos": records,
    }
    demo_set = DemoSet(trajectories, manifest)
    if out_dir is not None:
        save_demos(demo_set, out_dir, plot=plot)
    return demo_set


def trajectories_digest(trajectories: Sequence[Any]) -> str:
    """SHA-256 of trajectories' observations and actions: which demos a folder (or a run) holds."""
    sha = hashlib.sha256()
    for trajectory in trajectories:
        sha.update(np.ascontiguousarray(trajectory.obs, dtype=np.float32).tobytes())
        sha.update(np.ascontiguousarray(trajectory.acts, dtype=np.float32).tobytes())
    return sha.hexdigest()


def save_demos(demo_set: DemoSet, out_dir: str | os.PathLike, plot: bool = True) -> None:
    """Write a :class:`DemoSet` to ``out_dir``: trajectories, manifest and (optionally) the plot.

    Each is replaced atomically, the trajectories first; the manifest then names their digest, so
    that a kill between the two (old manifest, new trajectories) is found on loading, not misread.
    """
    import datasets
    from imitation.data import serialize

    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UserError(f"cannot write the demos to {out}: {error.strerror or error}") from None
    bars = datasets.is_progress_bar_enabled()
    datasets.disable_progress_bars()  # a bar for writing a handful of episodes is noise
    try:
        with atomic_path(out / TRAJECTORIES) as partial:
            serialize.save(partial, demo_set.trajectories)
    finally:
        if bars:
            datasets.enable_progress_bars()
    manifest = {**demo_set.manifest, DIGEST: trajectories_digest(demo_set.trajectories)}
    atomic_write_json(out / MANIFEST, manifest, indent=1)
    if plot:
        with atomic_path(out / PLOT) as partial:
            plot_demos(demo_set, partial)


def load_demos(out_dir: str | os.PathLike) -> DemoSet:
    """Read a folder written by :func:`build_demos`.

    Raises:
        UserError: ``out_dir`` is not a demos folder, or its files are garbled, cut short or do not
            belong together.
    """
    out = Path(out_dir)
    manifest_path = out / MANIFEST
    recover(out / TRAJECTORIES)
    if not manifest_path.is_file() or not (out / TRAJECTORIES).is_dir():
        raise UserError(f"{out}: not a demos folder (no {MANIFEST} and {TRAJECTORIES}/); build one with `watchdemo demos build`")
    manifest = read_json(manifest_path)
    if manifest.get("format") != FORMAT:
        raise UserError(f"{manifest_path}: unknown format {manifest.get('format')!r}, expected {FORMAT!r}")
    demos = manifest.get("demos")
    if not isinstance(demos, list) or not all(isinstance(d, dict) and "replay_success" in d for d in demos):
        raise UserError(f"{manifest_path}: no list of demos in it; build the demos again")
    try:
        trajectories = _read_trajectories(out / TRAJECTORIES)
    except Exception as error:  # a damaged dataset fails in pyarrow's and datasets' many ways
        raise UserError(f"{out / TRAJECTORIES}: unreadable ({one_line(error)}); build the demos again") from None
    digest = trajectories_digest(trajectories)
    if len(trajectories) != len(demos) or manifest.get(DIGEST, digest) != digest:
        raise UserError(
            f"{out}: {TRAJECTORIES}/ does not match {MANIFEST} (a build was cut short, or a file was changed); "
            "build the demos again"
        )
    return DemoSet(trajectories, manifest)


def _read_trajectories(folder: Path) -> list[Any]:
    """The trajectories in a dataset folder of ``imitation``'s ``serialize.save``, read column by column.

    Not with ``serialize.load``: that decodes each step's ``infos`` with jsonpickle, which runs code
    a crafted folder asks it to. Ours hold no infos, so that column is never read.
    """
    import datasets
    from imitation.data.types import TrajectoryWithRew

    dataset = datasets.load_from_disk(str(folder)).select_columns(["obs", "acts", "rews", "terminal"])
    return [
        TrajectoryWithRew(
            obs=np.asarray(row["obs"], dtype=np.float32),
            acts=np.asarray(row["acts"], dtype=np.float32),
            infos=None,
            terminal=bool(row["terminal"]),
            rews=np.asarray(row["rews"], dtype=np.float32),
        )
        for row in dataset
    ]


def summary_table(demo_set: DemoSet) -> str:
    """A plain-text table of the demos: goal, duration, corrections, replay outcome, wrist error."""
    header = f"{'demo':>4}  {'goal x,y,z (m)':<20} {'secs':>5} {'spread':>7} {'start/goal fix':>14} {'speed':>5}  {'replay':<9} {'miss':>7} {'wrist err':>9}"
    lines = [header, "-" * len(header)]
    for d in demo_set.demos:
        goal = ",".join(f"{v:.3f}" for v in d["goal"])
        outcome = "ok" if d["replay_success"] else ("collision" if d["collision"] else "missed")
        truth = f"{d['wrist_error_cm']:.1f} cm" if d.get("wrist_error_cm") is not None else "-"
        lines.append(
            f"{d['index']:>4}  {goal:<20} {d['duration_s']:>5.2f} {100 * d['wrist_spread_m']:>5.1f}cm "
            f"{100 * d['start_correction_m']:>5.1f}/{100 * d['goal_correction_m']:<4.1f}cm "
            f"{d['time_scale']:>5.2f}  {outcome:<9} {100 * d['placement_error_m']:>5.1f}cm {truth:>9}"
        )
    return "\n".join(lines)


def plot_demos(demo_set: DemoSet, path: str | os.PathLike) -> None:
    """Draw the shelf boards, each demo's wrist path and replayed tool path, and the goals, in 3-D."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from watchdemo.envs import goals as shelf

    figure = plt.figure(figsize=(8, 6.5))
    axes = figure.add_subplot(projection="3d")
    x0, x1, w = shelf.SHELF_FRONT_X, shelf.SHELF_BACK_X, shelf.SHELF_HALF_WIDTH
    boards = [[(x0, -w, z), (x1, -w, z), (x1, w, z), (x0, w, z)] for z in shelf.BOARD_TOPS]
    axes.add_collection3d(Poly3DCollection(boards, facecolor="burlywood", edgecolor="saddlebrown", alpha=0.35))
    colours = plt.colormaps["tab10"]
    for d in demo_set.demos:
        colour = colours(d["index"] % 10)
        wrist = np.asarray(d["wrist_world"])
        tool = np.asarray(d["tool_path_world"])
        axes.plot(*wrist.T, color=colour, alpha=0.45, linestyle="--", linewidth=1)
        if d.get("truth_wrist_world"):
            axes.plot(*np.asarray(d["truth_wrist_world"]).T, color="black", alpha=0.5, linestyle=":", linewidth=1)
        axes.plot(*tool.T, color=colour, linewidth=2, label=f"demo {d['index']} ({'ok' if d['replay_success'] else 'failed'})")
        axes.scatter(*np.asarray(d["goal"]), color=colour, marker="s", s=40, edgecolor="black")
    axes.scatter(*shelf.START_POSITION, color="black", marker="o", s=40, label="start")
    axes.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", xlim=(0.1, 0.7), ylim=(-0.3, 0.3), zlim=(0.0, 0.6))
    truth = any(d.get("truth_wrist_world") for d in demo_set.demos)
    axes.set_title("demos: estimated wrist (dashed)" + (", true wrist (dotted)" if truth else "") + ", replayed tool (solid)")
    axes.legend(loc="upper left", fontsize=7)
    axes.view_init(elev=20, azim=-125)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


# -- one session ---------------------------------------------------------------------------------


@dataclasses.dataclass
class FoundDemo:
    """A demo found in a session and placed in the robot's world, before it is replayed.

    Attributes:
        record: what ``demos.json`` keeps of it (session, rows, sources, timing, goal, paths,
            corrections, spread; replay and truth figures are added when it is replayed).
        path: the tool path to replay, ``(T, 3)`` world frame, one point per control step.
        clock_s: the watch time of each of its datagrams (to line it up with a truth file).
    """

    record: dict[str, Any]
    path: np.ndarray
    clock_s: np.ndarray


@dataclasses.dataclass
class _SessionDemos:
    demos: list[FoundDemo]
    notes: list[str]
    info: dict[str, Any]


def _session_demos(
    path: Path,
    predictor: Any,
    mc_samples: int,
    arm_lengths_m: tuple[float | None, float | None],
    timing: EnvTiming,
    start_world: np.ndarray,
) -> _SessionDemos:
    """Find, pose and retarget the demos of one session (replay is the caller's)."""
    from watchdemo.pose.calibration import calibrate, require_left_wrist
    from watchdemo.pose.run import arm_lengths
    from watchdemo.record.inspect import loss_line, loss_summary
    from watchdemo.record.session_io import read_session

    session = read_session(path)
    notes: list[str] = []
    if len(session.fields) < 100:
        raise UserError(f"{path}: only {len(session.fields)} IMU datagrams: nothing to build demos from")
    (upper, lower), note = arm_lengths(session.metadata, arm_lengths_m)
    notes.extend([note] if note else [])
    order = protocol.time_order(session.fields)
    if len(order) < len(session.fields):
        notes.append(f"{len(session.fields) - len(order)} duplicate datagrams dropped, reordered by the watch clock")
    fields = session.fields[order]
    times = protocol.watch_time_s(fields)
    try:
        calibration = calibrate(fields, session.metadata.get("app_version"))
    except UserError as error:
        raise UserError(f"{path}: {error}") from None
    require_left_wrist(calibration, session.metadata.get("handedness"), str(path))
    notes.extend(calibration.notes)
    origin_ns = int(session.receive_time_ns[0])
    notes.extend([line] if (line := loss_line(session.lost, origin_ns)) else [])
    lost_ranges = [(part.start_ns, part.end_ns) for part in session.lost.ranges if part.start_ns is not None]
    received_ns = session.receive_time_ns[order]
    features = predictor.features(fields, upper, lower, calibration)
    # The model's windows do not reach back across a long gap in the data.
    sequence_start = np.zeros(len(fields), dtype=np.int64)
    for row in segment.gaps(times):
        sequence_start[row:] = row

    # A deterministic pass over the whole session finds the rests; MC dropout then runs on the
    # demos' rows only (batched), its windows reaching back before each demo for context.
    mean_pose = predictor.predict_rows(features, sequence_start, upper, lower, 0)
    rests = segment.find_rests(
        fields, times, lambda rows: mean_pose.wrist_mean[rows], session.placement, _calibration_end(fields)
    )
    events, voice_note = _markers(session)
    notes.extend([voice_note] if voice_note else [])
    segmentation = segment.check_segments(_segments(events, session, order, fields, times, rests), times)
    notes += segmentation.notes
    demo_rows = [np.arange(seg.start, seg.stop) for seg in segmentation.segments]
    if demo_rows:
        import torch

        with torch.random.fork_rng():  # the same session gives the same demos, run after run
            torch.manual_seed(MC_SEED)
            pose = predictor.predict_rows(features, sequence_start, upper, lower, mc_samples, rows=np.concatenate(demo_rows))
        offsets = np.cumsum([0] + [len(rows) for rows in demo_rows])
    demos = []
    for number, (seg, rows) in enumerate(zip(segmentation.segments, demo_rows)):
        mine = slice(offsets[number], offsets[number + 1])
        path_found = retarget(times[rows], pose.wrist_mean[mine], session.placement, start_world, timing, seg.goal)
        begin = times[seg.start] - times[0]
        if path_found is None:
            notes.append(f"demo at {begin:.1f} s does not end on a shelf board: skipped")
            continue
        overlaps_loss = any(a <= received_ns[seg.stop - 1] and received_ns[seg.start] <= b for a, b in lost_ranges)
        if overlaps_loss:
            notes.append(f"demo at {begin:.1f} s spans data lost from the session file: check it before training on it")
        multimodal = float(np.mean(pose.multimodal[mine]))
        if multimodal > MULTIMODAL_WARN_FRACTION:
            notes.append(f"demo at {begin:.1f} s: the pose model was unsure between two arm poses {100 * multimodal:.0f}% of the time")
        record = {
            "session": str(path),
            "rows": [int(order[seg.start]), int(order[seg.stop - 1]) + 1],
            "segment_source": seg.source,
            "goal_source": seg.goal_source,
            "start_s": round(float(begin), 3),
            "duration_s": round(float(times[seg.stop - 1] - times[seg.start]), 3),
            "goal": np.round(path_found.goal, 4).tolist(),
            "wrist_world": np.round(path_found.wrist_world, 4).tolist(),
            "demo_wrist_world": np.round(path_found.demo_wrist_world, 4).tolist(),
            "wrist_spread_m": round(float(np.mean(pose.wrist_spread[mine])), 4),
            "multimodal_fraction": round(multimodal, 3),
            "overlaps_lost_data": overlaps_loss,
            "path_world": np.round(path_found.path, 4).tolist(),
            "start_correction_m": round(path_found.start_correction_m, 4),
            "goal_correction_m": round(path_found.goal_correction_m, 4),
            "clearance_correction_m": round(path_found.clearance_correction_m, 4),
            "time_scale": round(path_found.time_scale, 3),
        }
        demos.append(FoundDemo(record, path_found.path, times[rows]))
    info = {
        "placement": session.placement.to_dict(),
        "arm_lengths_m": [upper, lower],
        "calibration": calibration.source,
        "datagrams": int(len(fields)),
        "seconds": round(float(times[-1] - times[0]), 2),
        "complete": bool(session.complete),
        **loss_summary(session.lost, origin_ns),
    }
    return _SessionDemos(demos, notes, info)


def _markers(session: Any) -> tuple[list[dict[str, Any]], str | None]:
    """The session's start/stop/discard markers, in time order: its ``/demo/events``, or, when it has no
    start marker there but has audio, the markers spoken in it (with a note saying so)."""
    events = [e for e in session.events if e.get("kind") in ("start", "stop", "discard")]
    if not any(e["kind"] == "start" for e in events) and len(session.audio):
        from watchdemo.record.voice import MARKER_PHRASES, voice_events

        spoken = voice_events(session)
        said = ", ".join(f"{sum(e['kind'] == kind for e in spoken)} '{phrase}'" for kind, phrase in MARKER_PHRASES.items())
        if _paired(spoken):
            return spoken, f"markers came from voice (heard {said}), not from /demo/events"
        if spoken:
            return [], f"spoken markers do not pair up (heard {said}): a phrase was missed, so demos were found from rests"
    return sorted(events, key=lambda e: e["t_ns"]), None


def _paired(events: list[dict[str, Any]]) -> bool:
    """Whether markers come as start, then stop or discard, again and again: none was missed.

    The recogniser misses phrases (``experiments/voice_commands.py``); a missed 'finish recording' would
    drop a demo, so markers that do not pair up are not trusted at all.
    """
    kinds = [e["kind"] for e in events]
    starts, ends = kinds[::2], kinds[1::2]
    return len(starts) == len(ends) > 0 and set(starts) == {"start"} and set(ends) <= {"stop", "discard"}


def _segments(
    events: list[dict[str, Any]], session: Any, order: np.ndarray, fields: np.ndarray, times: np.ndarray, rests: segment.Rests
) -> segment.Segmentation:
    """Segment by the markers when there are start markers, else by the motion."""
    if any(e["kind"] == "start" for e in events):
        receive = np.maximum.accumulate(session.receive_time_ns[order])
        rows = np.clip(np.searchsorted(receive, [e["t_ns"] for e in events]), 0, len(fields) - 1)
        return segment.segment_by_events(events, rows, len(fields))
    return segment.segment_by_motion(rests, times)


def _calibration_end(fields: np.ndarray) -> int:
    """First row that carries the watch's calibration (0 when none does): demos come after it."""
    calibrated = np.flatnonzero(fields[:, protocol.IMU_INDEX["cal_pressure"]] != 0.0)
    return int(calibrated[0]) if len(calibrated) else 0


class _Truth:
    """The virtual watch's ground truth of a session, looked up by the watch clock."""

    def __init__(self, clock_s: np.ndarray, wrist_world: np.ndarray):
        order = np.argsort(clock_s)
        self.clock_s, self.wrist_world = clock_s[order], wrist_world[order]

    @classmethod
    def load(cls, path: str | os.PathLike) -> _Truth:
        from watchdemo.sim.virtual_session import read_truth

        truth = read_truth(path)
        return cls(truth.watch_time_s(), truth["wrist_world"])

    def compare(self, clock_s: np.ndarray, demo_wrist: np.ndarray, pose_wrist: np.ndarray) -> dict[str, Any]:
        """The true wrist path at the same datagrams and its mean distance (cm) to the demo's wrist
        path (``wrist_error_cm``) and to the pose model's, before anchoring (``pose_wrist_error_cm``)."""
        index = np.clip(np.searchsorted(self.clock_s, clock_s), 0, len(self.clock_s) - 1)
        matched = np.abs(self.clock_s[index] - clock_s) < 1e-6
        if not matched.any():
            return {"wrist_error_cm": None, "pose_wrist_error_cm": None, "truth_wrist_world": None}
        true = self.wrist_world[index[matched]]

        def error_cm(path: np.ndarray) -> float:
            return round(100.0 * float(np.linalg.norm(path[matched] - true, axis=1).mean()), 2)

        return {
            "wrist_error_cm": error_cm(demo_wrist),
            "pose_wrist_error_cm": error_cm(pose_wrist),
            "truth_wrist_world": np.round(true, 4).tolist(),
        }
