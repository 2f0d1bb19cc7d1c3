"""The channels ``watchdemo live`` adds to a session file, beside the recorder's ``/watch/...``.

All JSON, one message per event, logged at the host time it refers to:

* ``/pose/wrist``: every IMU datagram's estimate: the wrist and elbow in the body frame and the
  wrist mapped into the robot's world, the wrist's spread, whether the samples are multimodal,
  and why the follow gate did not take it (or null).
* ``/voice/commands``: every phrase recognised, when it was said and decided, and whether the
  task applied it.
* ``/robot/state``: every control step: the mode, the commanded and the reached tool position,
  the gripper, the held cube, and the cubes' positions.
"""

from __future__ import annotations

TOPIC_POSE = "/pose/wrist"
TOPIC_VOICE = "/voice/commands"
TOPIC_ROBOT = "/robot/state"

_VECTOR = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}

POSE_SCHEMA_NAME = "watchdemo.LivePose"
POSE_SCHEMA = {
    "type": "object",
    "properties": {
        "wrist_body": _VECTOR,
        "elbow_body": _VECTOR,
        "wrist_world": _VECTOR,
        "spread_m": {"type": "number"},
        "multimodal": {"type": "boolean"},
        "held_because": {"type": ["string", "null"]},
    },
}
VOICE_SCHEMA_NAME = "watchdemo.VoiceCommand"
VOICE_SCHEMA = {
    "type": "object",
    "properties": {
        "command": {"type": "string"},
        "margin": {"type": "number"},
        "said_from_ns": {"type": "integer"},
        "said_to_ns": {"type": "integer"},
        "applied": {"type": "boolean"},
        "mode": {"type": "string"},
    },
}
ROBOT_SCHEMA_NAME = "watchdemo.RobotState"
ROBOT_SCHEMA = {
    "type": "object",
    "properties": {
        "mode": {"type": "string"},
        "target": _VECTOR,
        "tool": _VECTOR,
        "grip": {"type": "boolean"},
        "held": {"type": ["integer", "null"]},
        "cubes": {"type": "array", "items": _VECTOR},
        "stalled": {"type": "boolean"},
    },
}
