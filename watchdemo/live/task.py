"""The seed paper's intervention protocol (section V-A): spoken commands switch what drives the robot.

Three modes. ``work``: the scripted worker moves cubes to the tray. ``halt``: the tool holds where
it was when the mode began, gripper as it was. ``follow``: the tool goes to the wrist (mapped into
the robot's world) and follows it, as far as the :class:`~watchdemo.live.follow.FollowGate` trusts
the estimate; when the stream stalls it holds where it is. The commands:

========================  ======================================================
"stop"                    any mode to ``halt``
"follow me"               ``halt`` or ``follow`` to ``follow`` (again: the smoothing restarts)
"open gripper"            release what the gripper holds; ``follow`` to ``halt``
"go back"                 ``halt`` or ``follow`` to ``work``: the worker carries on from there
========================  ======================================================

The worker moves at :data:`WORK_SPEED`, a collaborative robot's pace beside a person; following
may go at the scene's top speed, so the tool keeps up with the hand.

A command that does not apply in the current mode ("open gripper" while the robot works) is logged
and ignored: a misheard word must not drop a cube the robot is carrying. Where the tool may go
and how fast is the scene's to enforce (every target passes its ``safe_target`` and speed bounds).
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Any, Protocol

import numpy as np

from watchdemo.live.follow import FollowGate

#: The tool's top speed while the worker drives it, m/s: about what collaborative robots keep to
#: near people (ISO/TS 15066's transient-contact figures are of that order), and slow enough that a
#: person who sees the robot grasp a cube can say "stop" before it has let go (the command takes
#: a second or two to act; at 0.4 m/s a carry took 1.9 s, and many stops came too late).
WORK_SPEED = 0.2


class Mode(str, enum.Enum):
    WORK = "work"
    HALT = "halt"
    FOLLOW = "follow"


#: The modes each command applies in, and the mode it leads to.
TRANSITIONS = {
    "stop": ({Mode.WORK, Mode.HALT, Mode.FOLLOW}, Mode.HALT),
    "follow me": ({Mode.HALT, Mode.FOLLOW}, Mode.FOLLOW),
    "open gripper": ({Mode.HALT, Mode.FOLLOW}, Mode.HALT),
    "go back": ({Mode.HALT, Mode.FOLLOW}, Mode.WORK),
}


class Scene(Protocol):
    """What the task needs of the robot's scene (:class:`watchdemo.envs.intervention.InterventionScene`)."""

    @property
    def tool_position(self) -> np.ndarray: ...

    def step(self, target: np.ndarray, grip: bool, speed: float | None = None) -> None: ...


class Worker(Protocol):
    """What drives the robot in ``work`` mode (:class:`watchdemo.envs.intervention.ScriptedWorker`)."""

    def action(self, scene: Any) -> tuple[np.ndarray, bool]: ...


@dataclasses.dataclass(frozen=True)
class CommandRecord:
    """A command the task was given: when, whether it applied, and the mode after it."""

    t_ns: int
    command: str
    applied: bool
    mode: str


class InterventionTask:
    """The intervention protocol over a scene (see the module docstring)."""

    def __init__(self, scene: Scene, worker: Worker, gate: FollowGate):
        self.scene = scene
        self.worker = worker
        self.gate = gate
        self.mode = Mode.WORK
        self.grip = False
        self.log: list[CommandRecord] = []
        self._hold_at: np.ndarray | None = None

    def command(self, command: str, t_ns: int) -> bool:
        """Apply a recognised command; return whether it applied in the current mode."""
        if command not in TRANSITIONS:
            return False  # a recording marker: not the robot's business
        modes, after = TRANSITIONS[command]
        applied = self.mode in modes
        if applied:
            if command == "open gripper":
                self.grip = False
            if after == Mode.FOLLOW:
                self.gate.restart()
            if after == Mode.HALT:
                self._hold_at = np.array(self.scene.tool_position, dtype=float)
            self.mode = after
        self.log.append(CommandRecord(int(t_ns), command, applied, self.mode.value))
        return applied

    def control(self, now_ns: int) -> tuple[np.ndarray, bool, float | None]:
        """The tool target, gripper command and speed cap (None: the scene's own) for this control step."""
        if self.mode == Mode.WORK:
            target, self.grip = self.worker.action(self.scene)
            return np.asarray(target, dtype=float), self.grip, WORK_SPEED
        if self.mode == Mode.FOLLOW:
            wrist = self.gate.target(now_ns)
            if wrist is not None:
                self._hold_at = None
                return wrist, self.grip, None
        if self._hold_at is None:  # just stalled, or nothing trusted yet: stop where the tool is
            self._hold_at = np.array(self.scene.tool_position, dtype=float)
        return self._hold_at.copy(), self.grip, None
