"""What the shelf env observes, part by part: the one place the observation layout is written down.

The Dict observation has ``achieved_goal`` (the cube's centre), ``desired_goal`` (the goal) and
``observation``, the concatenation of :data:`OBSERVATION_PARTS`. Learners see it flattened by
``gymnasium.wrappers.FlattenObservation``, which orders the Dict's keys by name; :func:`flat_names`
and :func:`flat_slice` give that layout, and :func:`join_flat` and :func:`split_flat` go between
the two forms, so no other module counts columns.
"""

from __future__ import annotations

import numpy as np

#: The parts of the ``observation`` vector, in order, with their sizes.
OBSERVATION_PARTS: tuple[tuple[str, int], ...] = (
    ("tool", 3),  # tool point position, env world frame (m)
    ("tool_velocity", 3),  # its linear velocity (m/s)
    ("cube_velocity", 3),  # the cube's linear velocity (m/s)
    ("released", 1),  # 1 once the release command was given
    ("elapsed_fraction", 1),  # steps taken / horizon
)
#: The goal parts of the Dict observation, each a position (3).
GOAL_KEYS = ("achieved_goal", "desired_goal")
OBSERVATION_SIZE = sum(size for _, size in OBSERVATION_PARTS)


def observation_slice(name: str) -> slice:
    """Where part ``name`` of :data:`OBSERVATION_PARTS` sits in the ``observation`` vector."""
    start = 0
    for part, size in OBSERVATION_PARTS:
        if part == name:
            return slice(start, start + size)
        start += size
    raise KeyError(f"no observation part {name!r}; parts: {', '.join(p for p, _ in OBSERVATION_PARTS)}")


def _flat_parts() -> list[tuple[str, int]]:
    """(name, size) of the flattened observation's parts, in FlattenObservation's (sorted keys) order."""
    keys = sorted((*GOAL_KEYS, "observation"))
    parts: list[tuple[str, int]] = []
    for key in keys:
        parts.extend(OBSERVATION_PARTS if key == "observation" else [(key, 3)])
    return parts


def flat_slice(name: str) -> slice:
    """Where part ``name`` (a goal key or an observation part) sits in the flattened observation."""
    start = 0
    for part, size in _flat_parts():
        if part == name:
            return slice(start, start + size)
        start += size
    raise KeyError(f"no observation part {name!r}")


def flat_names() -> tuple[str, ...]:
    """A name for every column of the flattened observation (``tool_x``, ..., ``released``)."""
    names: list[str] = []
    for part, size in _flat_parts():
        names.extend([part] if size == 1 else [f"{part}_{axis}" for axis in "xyz"[:size]])
    return tuple(names)


def _key_sizes() -> list[tuple[str, int]]:
    """(key, size) of the Dict observation's parts in FlattenObservation's (sorted keys) order."""
    return [(key, OBSERVATION_SIZE if key == "observation" else 3) for key in sorted((*GOAL_KEYS, "observation"))]


def join_flat(obs: dict) -> np.ndarray:
    """Dict observations (each part ``(..., size)``) as flattened ones ``(..., 17)``, as learners see them."""
    return np.concatenate([np.asarray(obs[key]) for key, _ in _key_sizes()], axis=-1)


def split_flat(flat: np.ndarray) -> dict[str, np.ndarray]:
    """Flattened observations ``(..., 17)`` back into the Dict's parts, the inverse of :func:`join_flat`."""
    parts, start = {}, 0
    for key, size in _key_sizes():
        parts[key] = np.asarray(flat)[..., start : start + size]
        start += size
    return parts
