"""The simulated workspace: the goal-conditioned MuJoCo shelf-placement env and its goal sets.

Importing this package registers ``watchdemo/ShelfPlace-v0`` with Gymnasium and nothing heavier:
MuJoCo loads only when an env is made, so ``watchdemo.envs.goals`` stays cheap to import. Where
there is no display it also picks EGL for MuJoCo's offscreen rendering (``MUJOCO_GL``, which
MuJoCo reads when it loads), unless the caller chose a backend already.
"""

from __future__ import annotations

import importlib
import os
from typing import Any

import gymnasium

if "DISPLAY" not in os.environ:
    os.environ.setdefault("MUJOCO_GL", "egl")

gymnasium.register(id="watchdemo/ShelfPlace-v0", entry_point="watchdemo.envs.shelf_env:ShelfPlaceEnv")

#: Public names loaded from ``watchdemo.envs.shelf_env`` on first use.
_LAZY = {"ShelfPlaceEnv", "make_env"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module("watchdemo.envs.shelf_env"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
