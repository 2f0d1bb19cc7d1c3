"""Where the demonstrating person stood in the robot's world: the whole retargeting transform.

The body frame has its origin at the left shoulder, x forward (the facing direction found by
calibration), y left, z up. The env world frame has the robot base at the origin, z up, x towards
the shelf. A :class:`Placement` says where the shoulder stood in the env world and which way the
person faced; an optional scale and offset are applied last, and are always stated in the session's
metadata, never applied silently.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np


@dataclasses.dataclass(frozen=True)
class Placement:
    """The person's shoulder position and facing direction in the env world frame.

    Attributes:
        shoulder: left shoulder position in the env world, metres.
        facing_rad: angle of the body's forward (x) axis about the world z axis, radians;
            0 means the person faces the world's +x (towards the shelf).
        scale: factor applied to body-frame positions before they are placed.
        offset: added in the world frame after scaling and placing, metres.
    """

    shoulder: tuple[float, float, float] = (0.20, 0.10, 0.45)
    facing_rad: float = 0.0
    scale: float = 1.0
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def rotation(self) -> np.ndarray:
        """Rotation matrix from body to world axes (a rotation about z by ``facing_rad``)."""
        c, s = math.cos(self.facing_rad), math.sin(self.facing_rad)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def body_to_world(self, points: np.ndarray) -> np.ndarray:
        """Map body-frame points ``(..., 3)`` (shoulder origin) to env world points."""
        points = np.asarray(points, dtype=float)
        return (self.scale * points) @ self.rotation().T + np.add(self.shoulder, self.offset)

    def world_to_body(self, points: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`body_to_world`."""
        points = np.asarray(points, dtype=float) - np.add(self.shoulder, self.offset)
        return (points @ self.rotation()) / self.scale

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able form, as stored in a session's metadata."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Placement:
        """Build from :meth:`to_dict` output (missing keys take the defaults)."""
        known = {f.name for f in dataclasses.fields(cls)}
        values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in data.items() if k in known}
        return cls(**values)


#: Where the virtual human stands unless told otherwise: just behind the shelf's front, to its left.
DEFAULT_PLACEMENT = Placement()
