"""One live session: each datagram's arm pose, the voice commands and the robot, in the recorder's loop.

:class:`LiveSession` is the recorder's :class:`~watchdemo.record.recorder.Listener`, so the session
file is written exactly as ``watchdemo record`` writes it, plus the live channels
(:mod:`watchdemo.live.channels`). Per IMU datagram: one streaming pose estimate (150 MC samples,
the seed paper's figure) and the wrist's dead-reckoned move (:mod:`watchdemo.live.wrist_motion`),
mapped into the robot's world and put through the follow gate. Per
audio datagram: the samples go to the voice process. Per tick: the commands it decided go to the
task, and the robot's scene advances in real time, one control step per ``1/control_hz``.

Latency is measured per datagram from its arrival to the control step that first steers by it
(the robot's new target), or, for a virtual watch that says when it sent each datagram, from
the send; ``experiments/bench_live.py`` reports both.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from typing import Any

import numpy as np

from watchdemo.core.placement import Placement
from watchdemo.live import channels
from watchdemo.live.follow import FollowGate
from watchdemo.live.task import InterventionTask, Mode
from watchdemo.live.wrist_motion import WristMotion
from watchdemo.record.protocol import CLOCK, ROTVEC

#: Most control steps taken in one tick to catch up; a longer pause is skipped, not replayed.
MAX_CATCH_UP_STEPS = 5


@dataclasses.dataclass(frozen=True)
class RobotView:
    """What a person watching the robot sees, as of the last control step."""

    t_ns: int
    mode: str
    tool: np.ndarray
    tool_speed: float
    held: int | None
    cubes: np.ndarray
    in_tray: np.ndarray


def clock_key(fields: np.ndarray) -> bytes:
    """A datagram's identity: its watch-clock fields as float32 bytes (sender and receiver agree)."""
    return np.asarray(fields, dtype=np.float32)[CLOCK].tobytes()


class LiveSession:
    """The live pipeline over one stream (see the module docstring).

    Args:
        pose: a :class:`~watchdemo.pose.inference.StreamingPredictor` (body-frame wrist per datagram).
        placement: where the person stands in the robot's world.
        task: the intervention protocol, over its scene, worker and follow gate.
        voice: a :class:`~watchdemo.live.voice_stream.VoiceListener`, or None (commands off).
        views: what shows the session as it goes (:mod:`watchdemo.live.view`); none: headless.
        control_hz: the robot's control rate (its scene's).
    """

    tick_s = 0.005

    def __init__(self, pose: Any, placement: Placement, task: InterventionTask, voice: Any | None = None,
                 views: tuple[Any, ...] = (), control_hz: float = 50.0):
        self.pose = pose
        self.placement = placement
        self.task = task
        self.gate: FollowGate = task.gate
        self.wrist_motion = WristMotion()
        self.scene = task.scene
        self.voice = voice
        self.views = tuple(views)
        self.recorder: Any | None = None
        self.control_s = 1.0 / control_hz
        self.heard: list[Any] = []
        self.arrivals: dict[bytes, list[int]] = {}  # clock key -> [receive_ns, steered_ns]
        self.estimates: dict[bytes, np.ndarray] = {}  # clock key -> estimated wrist, body frame
        self.steps: list[tuple[int, str, np.ndarray]] = []  # (t_ns, mode, tool) per control step
        self.skipped_steps = 0
        self._waiting: list[bytes] = []  # datagrams no control step has steered by yet
        self._next_step_ns: int | None = None
        self._lock = threading.Lock()
        self._view: RobotView | None = None
        self._last_pose: Any = None
        self._one_thread = False

    def attach(self, recorder: Any) -> None:
        """Write the live channels into ``recorder``'s session file."""
        self.recorder = recorder

    # -- the recorder's Listener ------------------------------------------------------------------

    def on_imu(self, receive_ns: int, fields: np.ndarray) -> None:
        if not self._one_thread:
            # One datagram's pose is a one-step LSTM and a 150-sample head: 1.6 ms on one thread, but
            # 37-90 ms with torch's threads spinning against the voice process for two cores. The
            # setting is the calling thread's own (OpenMP's), so it is made in the loop's thread.
            import torch

            torch.set_num_threads(1)
            self._one_thread = True
        estimate = self.pose.push(fields)
        wrist, elbow = estimate.wrist_mean[0], estimate.elbow_mean[0]
        spread, modes = float(estimate.wrist_spread[0]), bool(estimate.multimodal[0])
        moved = None
        if self.gate.follow == "moves":
            # Uncalibrated (no calibration in the stream yet): the device frame stands in; the pose
            # estimate is as lost, and the first calibrated datagrams anchor both again.
            calibration = self.pose.calibration
            orientation = calibration.orientation(fields[ROTVEC]) if calibration is not None else np.eye(3)
            moved = self.wrist_motion.push(fields, orientation)
        reason = self.gate.update(receive_ns, wrist, spread, modes, moved)
        key = clock_key(fields)
        self.arrivals[key] = [receive_ns, 0]
        self.estimates[key] = wrist
        self._waiting.append(key)
        self._last_pose = (wrist, elbow, spread, modes)
        self._write(channels.TOPIC_POSE, channels.POSE_SCHEMA_NAME, channels.POSE_SCHEMA, receive_ns, {
            "wrist_body": wrist.tolist(), "elbow_body": elbow.tolist(),
            "wrist_world": self.placement.body_to_world(wrist).tolist(), "spread_m": spread,
            "multimodal": modes, "held_because": reason,
        })

    def on_audio(self, receive_ns: int, samples: np.ndarray) -> None:
        if self.voice is not None:
            self.voice.push(receive_ns, samples)

    def on_tick(self, now_ns: int) -> None:
        if self.voice is not None:
            for heard in self.voice.poll():
                self._command(heard)
        if self._next_step_ns is None:
            self._next_step_ns = now_ns
        steps = 0
        while self._next_step_ns <= now_ns:
            if steps == MAX_CATCH_UP_STEPS:
                behind = (now_ns - self._next_step_ns) // int(self.control_s * 1e9) + 1
                self.skipped_steps += int(behind)
                self._next_step_ns += int(behind * self.control_s * 1e9)
                break
            self._control_step(time.time_ns())
            self._next_step_ns += int(self.control_s * 1e9)
            steps += 1
        for view in self.views:
            view.update(now_ns, self)

    # -- what others read ---------------------------------------------------------------------------

    def robot_view(self) -> RobotView | None:
        """The robot as of the last control step (safe to call from another thread)."""
        with self._lock:
            return self._view

    @property
    def last_pose(self) -> tuple[np.ndarray, np.ndarray, float, bool] | None:
        """The last datagram's (wrist, elbow) in the body frame, spread and multimodality."""
        return self._last_pose

    def finish(self) -> None:
        """The stream is over: take the commands the voice process still decides."""
        if self.voice is not None:
            for heard in self.voice.close():
                self._command(heard)

    def run_robot(self, seconds: float) -> None:
        """Step the robot on its own, in real time, for ``seconds`` (the stream is over)."""
        until = time.monotonic() + seconds
        while time.monotonic() < until:
            self._control_step(time.time_ns())
            time.sleep(self.control_s)

    # -- inside --------------------------------------------------------------------------------------

    def _command(self, heard: Any) -> None:
        applied = self.task.command(heard.phrase, heard.decided_ns)
        self.heard.append((heard, applied))
        self._write(channels.TOPIC_VOICE, channels.VOICE_SCHEMA_NAME, channels.VOICE_SCHEMA, heard.decided_ns, {
            "command": heard.phrase, "margin": heard.margin, "said_from_ns": heard.start_ns,
            "said_to_ns": heard.end_ns, "applied": applied, "mode": self.task.mode.value,
        })

    def _control_step(self, now_ns: int) -> None:
        target, grip, speed = self.task.control(now_ns)
        for key in self._waiting:
            self.arrivals[key][1] = now_ns
        self._waiting.clear()
        self.scene.step(target, grip, speed)
        tool = np.array(self.scene.tool_position)
        cubes = np.array(self.scene.cube_positions)
        mode = self.task.mode.value
        self.steps.append((now_ns, mode, tool))
        with self._lock:
            self._view = RobotView(now_ns, mode, tool, float(np.linalg.norm(self.scene.tool_velocity)),
                                   self.scene.held, cubes, np.array(self.scene.in_tray))
        self._write(channels.TOPIC_ROBOT, channels.ROBOT_SCHEMA_NAME, channels.ROBOT_SCHEMA, now_ns, {
            "mode": mode, "target": np.asarray(target, dtype=float).tolist(), "tool": tool.tolist(),
            "grip": bool(grip), "held": self.scene.held, "cubes": cubes.tolist(),
            "stalled": self.task.mode == Mode.FOLLOW and self.gate.stalled(now_ns),
        })

    def _write(self, topic: str, schema_name: str, schema: dict, t_ns: int, message: dict) -> None:
        if self.recorder is not None:
            self.recorder.write_json(topic, schema_name, schema, int(t_ns), message)
