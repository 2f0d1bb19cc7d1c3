"""Where things sit in the flattened shelf observation (17 values) that every learner sees.

``gymnasium.wrappers.FlattenObservation`` concatenates the Dict's parts in key order:
``achieved_goal`` (cube centre), ``desired_goal`` (the goal), ``observation`` (tool position,
tool velocity, cube velocity, released flag, elapsed fraction of the episode).
"""

from __future__ import annotations

ACHIEVED = slice(0, 3)
DESIRED = slice(3, 6)
TOOL = slice(6, 9)
RELEASED = 15
ELAPSED = 16
SIZE = 17
