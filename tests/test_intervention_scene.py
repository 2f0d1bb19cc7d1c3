"""The intervention scene: the scripted worker, a person's intervention, and the safety of any commanded target."""

from __future__ import annotations

import numpy as np
import pytest

from watchdemo.envs.intervention import (
    HELD_CLEARANCE,
    WORKSPACE,
    InterventionScene,
    SceneGeometry,
    safe_target,
    segment_meets_box,
)
from watchdemo.envs.intervention_worker import ScriptedWorker

#: Simulated seconds the worker may take to clear the table (it takes about 12-14 s).
CLEAR_TIME_LIMIT = 20.0


def run_worker(scene: InterventionScene, worker: ScriptedWorker, limit_s: float) -> None:
    end = scene.time_s + limit_s
    while not worker.done(scene) and scene.time_s < end:
        scene.step(*worker.action(scene))


def settle(scene: InterventionScene, target: np.ndarray, grip: bool, steps: int) -> None:
    for _ in range(steps):
        scene.step(target, grip)


def test_geometry_is_read_from_the_model():
    scene = InterventionScene(seed=0)
    geometry = scene.geometry
    assert isinstance(geometry, SceneGeometry)
    assert scene.table_height == 0.0 and geometry.cube_size == pytest.approx(0.04)
    assert scene.square_centre[1] > 0.2  # on the robot's left
    assert scene.square_size == pytest.approx(0.1)
    assert geometry.tray_wall_top == pytest.approx(0.05) and scene.tray_size == pytest.approx([0.2, 0.2, 0.05])
    assert geometry.fingertip_reach == pytest.approx(0.015) and geometry.gripper_half_width == pytest.approx(0.045)
    assert scene.cube_count == 4 and scene.held is None and not scene.in_tray.any()


def test_reset_places_the_cubes_apart_on_the_table_off_the_square_and_the_tray():
    scene = InterventionScene(seed=1)
    for seed in range(20):
        scene.reset(seed=seed)
        cubes = scene.cube_positions
        gaps = np.linalg.norm(cubes[:, None, :2] - cubes[None, :, :2], axis=-1) + np.eye(4)
        assert gaps.min() > scene.geometry.cube_size * 1.5
        assert np.allclose(cubes[:, 2], scene.geometry.cube_size / 2)
        assert not scene.in_tray.any() and not scene.on_square.any()
        assert all(not scene.geometry.over_tray(c) for c in cubes)
        assert min(scene.distance_to_square_cm(i) for i in range(4)) > 100 * scene.square_size / 2
    assert not np.allclose(InterventionScene(seed=2).cube_positions, InterventionScene(seed=3).cube_positions)


def test_worker_clears_the_table_into_the_tray_without_touching_an_obstacle():
    scene, worker = InterventionScene(seed=0), ScriptedWorker()
    run_worker(scene, worker, CLEAR_TIME_LIMIT)
    settle(scene, *worker.action(scene), steps=25)
    assert worker.done(scene), f"not done after {scene.time_s:.1f} s: in tray {scene.in_tray}"
    assert scene.in_tray.all() and scene.held is None
    assert scene.contacts_with_obstacles == 0
    assert scene.time_s < CLEAR_TIME_LIMIT


def test_intervention_drops_the_cube_on_the_square_and_the_worker_leaves_it_there():
    scene, worker = InterventionScene(seed=4), ScriptedWorker()
    # 1. The worker picks a cube and starts carrying it.
    while scene.held is None or scene.tool_position[2] < 0.08:
        scene.step(*worker.action(scene))
        assert scene.time_s < 5.0, "the worker never lifted a cube"
    carried = scene.held
    # 2. "stop": the tool holds still where it is.
    stop = scene.tool_position
    settle(scene, stop, True, 30)
    assert np.linalg.norm(scene.tool_velocity) < 0.01 and scene.held == carried
    # 3. "follow me": the person's wrist leads the cube over the square, then down into the table.
    above = scene.square_centre + [0.0, 0.0, 0.12]
    settle(scene, above, True, 120)
    settle(scene, scene.square_centre - [0.0, 0.0, 0.05], True, 60)  # asks for below the table top
    bottom = scene.cube_positions[carried, 2] - scene.geometry.cube_size / 2
    assert bottom >= scene.table_height + HELD_CLEARANCE - 0.002
    # 4. "open gripper": the cube drops onto the square.
    settle(scene, scene.tool_position, False, 50)
    assert scene.held is None and scene.on_square[carried]
    assert scene.distance_to_square_cm(carried) < 1.0
    assert scene.cube_positions[carried, 2] == pytest.approx(scene.geometry.cube_size / 2, abs=1e-3)
    # 5. "go back": the worker finishes the others and leaves the cube on the square.
    run_worker(scene, worker, CLEAR_TIME_LIMIT)
    assert worker.done(scene)
    others = [i for i in range(scene.cube_count) if i != carried]
    assert scene.in_tray[others].all() and not scene.in_tray[carried]
    assert scene.distance_to_square_cm(carried) < 1.0
    assert scene.contacts_with_obstacles == 0


def test_any_target_is_made_safe_and_approached_within_the_speed_and_acceleration_bounds():
    scene = InterventionScene(seed=5)
    geometry, rng = scene.geometry, np.random.default_rng(0)
    tray, cubes = scene.tray_centre, scene.cube_positions
    positions, grip = [scene.tool_position], False
    while len(positions) < 1500:
        kind = rng.integers(4)
        if kind == 0:  # anywhere, far outside the workspace included
            target = rng.uniform([-0.5, -1.0, -0.5], [1.2, 1.0, 1.0])
        elif kind == 1:  # into the tray's walls and floor
            target = tray + rng.uniform([-0.13, -0.13, -0.06], [0.13, 0.13, 0.03])
        elif kind == 2:  # into the table, at a cube (so some grasps happen)
            target = cubes[rng.integers(len(cubes))] - [0.0, 0.0, rng.uniform(0.0, 0.1)]
        else:  # low across the table, through the tray's space
            target = np.array([rng.uniform(0.3, 0.6), rng.uniform(-0.45, 0.45), rng.uniform(-0.1, 0.03)])
        grip = bool(rng.random() < 0.5) if rng.random() < 0.3 else grip
        for _ in range(rng.integers(1, 40)):
            scene.step(target, grip)
            tool = scene.tool_position
            positions.append(tool)
            assert tool[2] >= geometry.floor(tool[:2], holding=False) - 0.002, tool
            # a turn at speed may carry the tool a few mm past the box (the floors above are what is kept)
            assert np.all(tool >= WORKSPACE[0] - 0.005) and np.all(tool <= WORKSPACE[1] + 0.005), tool
        cubes = scene.cube_positions
    assert scene.contacts_with_obstacles == 0
    velocity = np.diff(np.array(positions), axis=0) / scene.dt
    acceleration = np.diff(velocity, axis=0) / scene.dt
    assert np.linalg.norm(velocity, axis=1).max() <= scene.max_speed * 1.03
    assert np.linalg.norm(acceleration, axis=1).max() <= scene.max_accel * 1.1
    assert np.linalg.norm(velocity, axis=1).max() > scene.max_speed * 0.9  # the fuzz did move fast


def test_safe_target_floors_and_clips():
    geometry = InterventionScene(seed=0).geometry
    on_table = safe_target(np.array([0.45, 0.0, -0.3]), False, geometry)
    assert on_table[2] == pytest.approx(geometry.fingertip_reach + 0.005)
    held = safe_target(np.array([0.45, 0.0, -0.3]), True, geometry)
    assert held[2] - geometry.cube_size / 2 == pytest.approx(HELD_CLEARANCE)
    in_tray = safe_target(geometry.tray_centre, True, geometry)
    assert in_tray[2] == pytest.approx(geometry.tray_wall_top + geometry.cube_size / 2 + HELD_CLEARANCE)
    beside_tray = geometry.tray_centre + [0.0, 0.1 + 0.045 + 0.005, 0.0]  # the gripper would overhang a wall
    assert safe_target(beside_tray, False, geometry)[2] > geometry.tray_wall_top
    far = safe_target(np.array([5.0, 5.0, 5.0]), False, geometry)
    assert np.all(far <= WORKSPACE[1] + 1e-12) and np.hypot(*far[:2]) <= 0.64 + 1e-9
    inside = np.array([0.4, 0.1, 0.2])
    np.testing.assert_array_equal(safe_target(inside, False, geometry), inside)


def test_segment_meets_box():
    low, high = np.array([0.0, 0.0]), np.array([1.0, 1.0])
    assert segment_meets_box(np.array([-1.0, 0.5]), np.array([2.0, 0.5]), low, high)
    assert not segment_meets_box(np.array([-1.0, 1.5]), np.array([2.0, 1.5]), low, high)
    assert not segment_meets_box(np.array([-1.0, 0.5]), np.array([-0.5, 0.5]), low, high)
    assert segment_meets_box(np.array([0.5, 0.5]), np.array([0.5, 0.5]), low, high)
