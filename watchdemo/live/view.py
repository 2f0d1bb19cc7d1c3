"""The live view: the arm, the robot's scene and the task's state, on a Foxglove WebSocket server.

Open Foxglove (app or web) and connect to ``ws://HOST:PORT`` (default ``ws://localhost:8765``):

* ``/live/scene`` (``foxglove.SceneUpdate``, frame ``world``): the table, the tray and the square
  (read from the MuJoCo model's geometry), the cubes, the tool and where it is sent, and the arm:
  shoulder, elbow and wrist estimated from the watch, mapped into the robot's world, the wrist with a
  translucent sphere as wide as its spread (red when the follow gate holds at it);
* ``/live/state`` (JSON): the mode, the last command heard, why the gate holds, counters.

Updates go out at :data:`RATE_HZ`, in the recorder's loop, so a viewer costs the pose nothing
it would notice (building and sending one update takes well under a millisecond).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from watchdemo.core.errors import UserError

#: Updates per second.
RATE_HZ = 15.0
TOPIC_SCENE = "/live/scene"
TOPIC_STATE = "/live/state"
FRAME = "world"


class LiveView:
    """A Foxglove WebSocket server showing a :class:`~watchdemo.live.session.LiveSession`.

    Raises:
        UserError: the port cannot be opened.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8765):
        import foxglove
        from foxglove.channels import SceneUpdateChannel

        try:
            self.server = foxglove.start_server(name="watchdemo live", host=host, port=port)
        except Exception as error:  # the SDK raises its own error types for a port in use
            raise UserError(f"cannot start the Foxglove server on {host}:{port} ({error}); choose another --foxglove-port") from None
        self.port = self.server.port
        self._scene = SceneUpdateChannel(TOPIC_SCENE)
        self._state = foxglove.Channel(TOPIC_STATE, message_encoding="json")
        self._next_ns = 0

    def update(self, now_ns: int, session: Any) -> None:
        """Publish the session's state, at most :data:`RATE_HZ` times a second."""
        if now_ns < self._next_ns:
            return
        self._next_ns = now_ns + int(1e9 / RATE_HZ)
        self._scene.log(scene_update(now_ns, session), log_time=now_ns)
        self._state.log(json.dumps(state(session)).encode(), log_time=now_ns)

    def close(self) -> None:
        self.server.stop()


def state(session: Any) -> dict[str, Any]:
    """The task's state as the view's JSON channel shows it."""
    last = session.heard[-1] if session.heard else None
    return {
        "mode": session.task.mode.value,
        "last_command": None if last is None else last[0].phrase,
        "gate_holds_because": session.gate.last_reason,
        "followed": session.gate.counts.followed,
        "held": session.gate.counts.held,
        "stalls": session.gate.counts.stalls,
        "cube_held": session.scene.held,
    }


def scene_update(now_ns: int, session: Any) -> Any:
    """One ``SceneUpdate`` with every entity (see the module docstring)."""
    from foxglove.messages import Color, SceneUpdate

    geometry = session.scene.geometry
    entities = [
        _entity(now_ns, "table", cubes=[_cube(np.r_[geometry.square_centre[:2], geometry.table_height - 0.01],
                                              [1.2, 1.2, 0.02], Color(r=0.8, g=0.8, b=0.78, a=0.6))]),
        _entity(now_ns, "tray", cubes=[_cube(geometry.tray_centre, geometry.tray_size, Color(r=0.3, g=0.45, b=0.7, a=0.5))]),
        _entity(now_ns, "square", cubes=[_cube(geometry.square_centre + [0, 0, 0.001],
                                               [geometry.square_size, geometry.square_size, 0.002], Color(r=0, g=0, b=0, a=1))]),
        _entity(now_ns, "cubes", cubes=[_cube(c, [geometry.cube_size] * 3, Color(r=0.97, g=0.97, b=0.97, a=1))
                                        for c in session.scene.cube_positions]),
        _entity(now_ns, "tool", spheres=[_sphere(session.scene.tool_position, 0.025, Color(r=0.15, g=0.55, b=0.95, a=1))]),
    ]
    if session.last_pose is not None:
        wrist, elbow, spread, _ = session.last_pose
        placement = session.placement
        points = placement.body_to_world(np.array([np.zeros(3), elbow, wrist]))
        colour = Color(r=0.9, g=0.2, b=0.2, a=0.25) if session.gate.last_reason else Color(r=0.2, g=0.8, b=0.3, a=0.25)
        entities.append(_entity(now_ns, "arm", lines=[_line(points)],
                                spheres=[_sphere(points[2], 0.03, Color(r=0.95, g=0.6, b=0.1, a=1)),
                                         _sphere(points[2], max(2 * spread, 0.02), colour)]))
    return SceneUpdate(entities=entities)


def _timestamp(t_ns: int) -> Any:
    from foxglove.messages import Timestamp

    return Timestamp(sec=int(t_ns // 1_000_000_000), nsec=int(t_ns % 1_000_000_000))


def _entity(t_ns: int, name: str, **primitives: Any) -> Any:
    from foxglove.messages import SceneEntity

    return SceneEntity(timestamp=_timestamp(t_ns), frame_id=FRAME, id=name, **primitives)


def _pose(centre: np.ndarray) -> Any:
    from foxglove.messages import Pose, Quaternion, Vector3

    x, y, z = (float(v) for v in centre)
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(x=0, y=0, z=0, w=1))


def _cube(centre: np.ndarray, size: Any, colour: Any) -> Any:
    from foxglove.messages import CubePrimitive, Vector3

    sx, sy, sz = (float(v) for v in size)
    return CubePrimitive(pose=_pose(centre), size=Vector3(x=sx, y=sy, z=sz), color=colour)


def _sphere(centre: np.ndarray, diameter: float, colour: Any) -> Any:
    from foxglove.messages import SpherePrimitive, Vector3

    d = float(diameter)
    return SpherePrimitive(pose=_pose(centre), size=Vector3(x=d, y=d, z=d), color=colour)


def _line(points: np.ndarray) -> Any:
    from foxglove.messages import Color, LinePrimitive, LinePrimitiveLineType, Point3

    return LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=_pose(np.zeros(3)), thickness=0.015,
                         scale_invariant=False, points=[Point3(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in points],
                         color=Color(r=0.95, g=0.6, b=0.1, a=1))


class MujocoViewer:
    """MuJoCo's own passive viewer on the robot's scene, where a display exists.

    Raises:
        UserError: there is no display to open it on.
    """

    def __init__(self, scene: Any):
        import os

        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise UserError("--viewer needs a display (DISPLAY is not set); the Foxglove view works without one")
        import mujoco.viewer

        self._handle = mujoco.viewer.launch_passive(scene.model, scene.data)
        self._next_ns = 0

    def update(self, now_ns: int, session: Any) -> None:
        if now_ns >= self._next_ns and self._handle.is_running():
            self._next_ns = now_ns + int(1e9 / 30)
            self._handle.sync()

    def close(self) -> None:
        self._handle.close()
