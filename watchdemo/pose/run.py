"""``watchdemo pose run``: add the estimated arm pose to a session file as ``/pose/...`` channels.

Channels written (one message per IMU datagram, at the datagram's receive time):

- ``/pose/arm``: JSON, body frame (metres): ``wrist``, ``elbow`` (MC means), ``wrist_std``,
  ``elbow_std`` (per-axis spread), ``multimodal``, and ``wrist_world``, ``elbow_world`` placed in the
  env world frame by the session's placement.
- ``/pose/samples`` (with ``samples=True``): JSON, the MC samples ``wrist`` and ``elbow``, ``(S, 3)``.
- ``/pose/scene``: ``foxglove.SceneUpdate`` of the arm at up to :data:`SCENE_RATE_HZ` (a viewer
  needs no more, and it keeps runs fast), and ``/pose/tf``: ``foxglove.FrameTransform`` placing the
  body frame in the world (once, at the first datagram).

The session metadata gains a ``pose`` record: model, calibration used, arm lengths and MC samples.
Running again replaces the ``/pose`` channels of an earlier run.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from watchdemo.core.errors import UserError
from watchdemo.core.files import atomic_path
from watchdemo.pose.calibration import calibrate, require_left_wrist
from watchdemo.pose.inference import OFFLINE_MC_SAMPLES, PosePredictor
from watchdemo.pose.scene import arm_scene, body_transform
from watchdemo.record.inspect import loss_line, loss_summary
from watchdemo.record.protocol import time_order
from watchdemo.record.session_io import SessionWriter, copy_messages, read_session

TOPIC_ARM = "/pose/arm"
TOPIC_SAMPLES = "/pose/samples"
TOPIC_SCENE = "/pose/scene"
TOPIC_TF = "/pose/tf"
#: Most SceneUpdates per second of session time.
SCENE_RATE_HZ = 30.0
#: Arm lengths used when neither the command nor the session's metadata gives them (adult means).
DEFAULT_UPPER_ARM_M = 0.305
DEFAULT_LOWER_ARM_M = 0.255

_VECTOR = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
ARM_SCHEMA = {
    "title": "watchdemo.ArmPose",
    "description": "Estimated left-arm pose; body frame: origin left shoulder, x forward, y left, z up; metres.",
    "type": "object",
    "properties": {
        "wrist": _VECTOR,
        "elbow": _VECTOR,
        "wrist_std": _VECTOR,
        "elbow_std": _VECTOR,
        "wrist_world": _VECTOR,
        "elbow_world": _VECTOR,
        "multimodal": {"type": "boolean", "description": "wrist samples in two or more separate clusters"},
    },
    "required": ["wrist", "elbow", "wrist_std", "elbow_std", "multimodal"],
}
SAMPLES_SCHEMA = {
    "title": "watchdemo.ArmPoseSamples",
    "description": "MC-dropout samples of the wrist and elbow, body frame, metres.",
    "type": "object",
    "properties": {"wrist": {"type": "array", "items": _VECTOR}, "elbow": {"type": "array", "items": _VECTOR}},
}


@dataclasses.dataclass(frozen=True)
class RunReport:
    """What :func:`run_pose` did."""

    path: Path
    datagrams: int
    upper_arm_m: float
    lower_arm_m: float
    calibration_source: str
    calibration_notes: tuple[str, ...]
    loss_note: str | None  #: what the source file had lost, in one line (None: nothing)
    lost_seconds: float
    lost_messages: int
    mc_samples: int
    multimodal_share: float


def run_pose(
    src: str | os.PathLike,
    dst: str | os.PathLike | None = None,
    predictor: PosePredictor | None = None,
    mc_samples: int = OFFLINE_MC_SAMPLES,
    samples: bool = False,
    upper_arm_m: float | None = None,
    lower_arm_m: float | None = None,
    progress: bool = True,
) -> RunReport:
    """Estimate the arm pose of every datagram of ``src`` and write the ``/pose`` channels.

    ``dst`` defaults to ``src`` itself; either way it is replaced atomically (a kill leaves the old file). Arm lengths default to
    the session metadata's, then to :data:`DEFAULT_UPPER_ARM_M` and :data:`DEFAULT_LOWER_ARM_M`.
    """
    src = Path(src)
    dst = Path(dst) if dst is not None else src
    session = read_session(src, keep_messages=True)
    if len(session.fields) == 0:
        raise UserError(f"{src}: the session holds no IMU datagrams")
    (upper, lower), _ = arm_lengths(session.metadata, (upper_arm_m, lower_arm_m))
    order = time_order(session.fields)
    fields, times_ns = session.fields[order], session.receive_time_ns[order]
    predictor = predictor or PosePredictor.load()
    calibration = calibrate(fields, session.metadata.get("app_version"))
    require_left_wrist(calibration, session.metadata.get("handedness"), str(src))
    result = predictor.predict_session(
        fields, upper, lower, mc_samples=mc_samples, calibration=calibration, return_samples=samples
    )
    origin_ns = int(session.receive_time_ns[0])
    pose_metadata = {
        "model": predictor.metadata.get("name", "default"),
        "calibration": dataclasses.asdict(calibration),
        "upper_arm_m": upper,
        "lower_arm_m": lower,
        "mc_samples": mc_samples,
    }
    metadata = {key: value for key, value in session.metadata.items() if key != "complete"}
    metadata["pose"] = pose_metadata
    metadata["source_lost"] = loss_summary(session.lost, origin_ns)
    with atomic_path(dst) as partial, SessionWriter(partial, metadata) as writer:
        copy_messages(session.messages, writer, skip_prefix="/pose/")
        _write_pose(writer, session.placement, times_ns, result, progress)
    return RunReport(
        path=dst,
        datagrams=len(fields),
        upper_arm_m=upper,
        lower_arm_m=lower,
        calibration_source=calibration.source,
        calibration_notes=calibration.notes,
        loss_note=loss_line(session.lost, origin_ns),
        lost_seconds=session.lost.lost_seconds,
        lost_messages=session.lost.lost_messages,
        mc_samples=mc_samples,
        multimodal_share=float(result.multimodal.mean()),
    )


def arm_lengths(
    metadata: dict[str, Any], given: tuple[float | None, float | None]
) -> tuple[tuple[float, float], str | None]:
    """Upper and lower arm lengths for a session, and a note when defaults filled a gap.

    The one precedence of every stage: lengths given on the command line, then the session
    metadata's, then :data:`DEFAULT_UPPER_ARM_M` and :data:`DEFAULT_LOWER_ARM_M`.
    """
    stated = (metadata.get("upper_arm_m"), metadata.get("lower_arm_m"))
    defaults = (DEFAULT_UPPER_ARM_M, DEFAULT_LOWER_ARM_M)
    upper, lower = (g if g is not None else s if s is not None else d for g, s, d in zip(given, stated, defaults))
    note = None
    if any(g is None and s is None for g, s in zip(given, stated)):
        note = (
            f"the session does not state both arm lengths: using upper {upper} m, lower {lower} m "
            "(adult averages where missing; give --upper-arm/--lower-arm)"
        )
    return (float(upper), float(lower)), note


def _write_pose(writer: SessionWriter, placement, times: np.ndarray, result, progress: bool) -> None:
    columns = {
        "wrist": result.wrist_mean,
        "elbow": result.elbow_mean,
        "wrist_std": result.wrist_std,
        "elbow_std": result.elbow_std,
        "wrist_world": placement.body_to_world(result.wrist_mean),
        "elbow_world": placement.body_to_world(result.elbow_mean),
    }
    rows = {name: _rounded(values) for name, values in columns.items()}
    multimodal = result.multimodal.tolist()
    samples = None
    if result.wrist_samples is not None:
        samples = {"wrist": _rounded(result.wrist_samples), "elbow": _rounded(result.elbow_samples)}
    writer.write_protobuf(TOPIC_TF, int(times[0]), body_transform(int(times[0]), placement))
    next_scene_ns = int(times[0])
    for i in tqdm(range(len(times)), desc="write /pose", disable=not progress, unit="msg"):
        t = int(times[i])
        arm = {name: values[i] for name, values in rows.items()}
        arm["multimodal"] = multimodal[i]
        writer.write_json(TOPIC_ARM, ARM_SCHEMA["title"], ARM_SCHEMA, t, arm)
        if samples is not None:
            draws = {"wrist": samples["wrist"][i], "elbow": samples["elbow"][i]}
            writer.write_json(TOPIC_SAMPLES, SAMPLES_SCHEMA["title"], SAMPLES_SCHEMA, t, draws)
        if t >= next_scene_ns:
            scene = arm_scene(
                t, result.elbow_mean[i], result.wrist_mean[i], result.elbow_std[i], result.wrist_std[i], multimodal[i]
            )
            writer.write_protobuf(TOPIC_SCENE, t, scene)
            next_scene_ns = t + int(1e9 / SCENE_RATE_HZ)


def _rounded(values: np.ndarray) -> list:
    """Plain lists rounded to 10 µm: plenty, and it keeps the files small."""
    return np.round(values, 5).tolist()
