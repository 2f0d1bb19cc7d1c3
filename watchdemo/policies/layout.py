"""Where things sit in the flattened shelf observation that every learner sees.

Derived from the env's own layout (:mod:`watchdemo.envs.observation`), so it cannot drift from it.
"""

from __future__ import annotations

from watchdemo.envs.observation import flat_names, flat_slice

ACHIEVED = flat_slice("achieved_goal")
DESIRED = flat_slice("desired_goal")
TOOL = flat_slice("tool")
RELEASED = flat_slice("released").start
ELAPSED = flat_slice("elapsed_fraction").start
SIZE = len(flat_names())
