"""Foxglove scenes of evaluation episodes: the shelf, the goal, the tool's path and the cube, step by step.

Every control step of every episode is one ``foxglove.SceneUpdate`` in the env ``world`` frame
(metres, z up), so a viewer scrubbing through the file sees each placement unfold. The entities:

* ``shelf``: the shelf's boxes, read from the MuJoCo model itself (the ``shelf`` body's box geoms),
  so the drawing cannot drift from the physics;
* ``goal``: a translucent green cube where the cube should end up;
* ``cube``: the cube, where it is at that step;
* ``tool``: the tool point, and its path since the episode began (green for an episode that
  placed its cube, red for one that did not);
* ``label``: which goal and step this is, and the episode's outcome.

Each update carries every entity (not only what changed), so seeking anywhere shows the whole scene.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.TextPrimitive_pb2 import TextPrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

from watchdemo.envs.goals import CUBE_SIZE
from watchdemo.pose.scene import WORLD_FRAME, point, sphere, timestamp

SHELF_COLOUR = Color(r=0.6, g=0.45, b=0.3, a=0.35)
GOAL_COLOUR = Color(r=0.2, g=0.8, b=0.3, a=0.35)
CUBE_COLOUR = Color(r=0.95, g=0.55, b=0.1, a=1.0)
TOOL_COLOUR = Color(r=0.15, g=0.55, b=0.95, a=1.0)
PLACED_COLOUR = Color(r=0.1, g=0.7, b=0.2, a=1.0)
MISSED_COLOUR = Color(r=0.9, g=0.15, b=0.15, a=1.0)
TEXT_COLOUR = Color(r=1.0, g=1.0, b=1.0, a=1.0)
#: Where the label floats: above the shelf's middle.
LABEL_POSITION = np.array([0.5, 0.0, 0.75])
#: The unrotated orientation, w-x-y-z.
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


@functools.lru_cache(maxsize=1)
def shelf_boxes() -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]:
    """(centre, full size, quaternion w-x-y-z) of each of the shelf's boxes, world frame, from the MuJoCo model."""
    import mujoco

    from watchdemo.envs.shelf_env import MODEL_PATH

    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    shelf = model.body("shelf").id
    boxes = []
    for geom in np.flatnonzero((model.geom_bodyid == shelf) & (model.geom_type == mujoco.mjtGeom.mjGEOM_BOX)):
        quaternion = np.zeros(4)
        mujoco.mju_mat2Quat(quaternion, data.geom_xmat[geom])
        boxes.append((data.geom_xpos[geom].copy(), 2 * model.geom_size[geom].copy(), quaternion))
    return tuple(boxes)


def _pose(centre: np.ndarray, quaternion: np.ndarray = IDENTITY) -> Pose:
    w, x, y, z = (float(v) for v in quaternion)
    return Pose(position=Vector3(x=float(centre[0]), y=float(centre[1]), z=float(centre[2])),
                orientation=Quaternion(w=w, x=x, y=y, z=z))


def _cube(centre: np.ndarray, size: np.ndarray, colour: Color, quaternion: np.ndarray = IDENTITY) -> CubePrimitive:
    return CubePrimitive(pose=_pose(centre, quaternion), size=Vector3(x=float(size[0]), y=float(size[1]), z=float(size[2])), color=colour)


def _entity(t_ns: int, name: str, **primitives: Any) -> SceneEntity:
    return SceneEntity(timestamp=timestamp(t_ns), frame_id=WORLD_FRAME, id=name, **primitives)


def step_scene(
    t_ns: int, goal: np.ndarray, tool_so_far: np.ndarray, cube: np.ndarray, placed: bool, label: str
) -> SceneUpdate:
    """The scene at one step: the shelf, the goal, the cube at ``cube`` and the tool's path ``tool_so_far``."""
    shelf = [_cube(centre, size, SHELF_COLOUR, quaternion) for centre, size, quaternion in shelf_boxes()]
    path = LinePrimitive(
        type=LinePrimitive.LINE_STRIP,
        pose=_pose(np.zeros(3)),
        thickness=0.006,
        points=[point(p) for p in tool_so_far],
        color=PLACED_COLOUR if placed else MISSED_COLOUR,
    )
    text = TextPrimitive(pose=_pose(LABEL_POSITION), billboard=True, font_size=14, scale_invariant=True,
                         color=TEXT_COLOUR, text=label)
    cube_size = np.full(3, CUBE_SIZE)
    return SceneUpdate(entities=[
        _entity(t_ns, "shelf", cubes=shelf),
        _entity(t_ns, "goal", cubes=[_cube(goal, cube_size, GOAL_COLOUR)]),
        _entity(t_ns, "cube", cubes=[_cube(cube, cube_size, CUBE_COLOUR)]),
        _entity(t_ns, "tool", spheres=[sphere(tool_so_far[-1], np.full(3, 0.015), TOOL_COLOUR)], lines=[path]),
        _entity(t_ns, "label", texts=[text]),
    ])


def episode_scenes(index: int, count: int, result: Any, start_ns: int, dt: float) -> Iterator[tuple[int, SceneUpdate]]:
    """(log time, scene) of every step of goal ``index``'s episode (of ``count``), from ``start_ns``.

    ``result`` is a :class:`watchdemo.policies.evaluate.GoalResult`.
    """
    episode = result.episode
    cube = episode.obs["achieved_goal"]
    outcome = (f"placed, {100 * result.placement_error:.1f} cm off" if result.success
               else f"not placed, {100 * result.placement_error:.1f} cm off" + (", struck the shelf" if result.collision else ""))
    for step in range(len(episode.tool_path)):
        t_ns = start_ns + round(step * dt * 1e9)
        label = f"goal {index + 1}/{count}, step {step}: {outcome}"
        yield t_ns, step_scene(t_ns, result.goal, episode.tool_path[: step + 1], cube[step], result.success, label)
