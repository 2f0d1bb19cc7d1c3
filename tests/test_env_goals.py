"""Goal sets and shelf geometry: the sets are what they say, and the model matches the constants."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from watchdemo.core.errors import UserError
from watchdemo.core.placement import DEFAULT_PLACEMENT
from watchdemo.envs import goals as shelf

HUMAN_REACH = 0.48


def test_demo_set_is_three_across_on_each_board():
    demo = shelf.goal_set("demo")
    assert demo.shape == (6, 3)
    np.testing.assert_allclose(demo[:, 0], shelf.DEMO_X)
    for board, top in enumerate(shelf.BOARD_TOPS):
        on_board = demo[np.isclose(demo[:, 2], top + shelf.CUBE_HALF)]
        np.testing.assert_allclose(sorted(on_board[:, 1]), shelf.DEMO_Y)


def test_between_goals_are_midpoints_of_neighbouring_demo_goals():
    demo, between = shelf.goal_set("demo"), shelf.goal_set("between")
    assert between.shape == (4, 3)
    midpoints = np.array([(demo[i] + demo[i + 1]) / 2 for i in (0, 1, 3, 4)])
    np.testing.assert_allclose(between, midpoints)
    assert not any(np.allclose(g, d) for g in between for d in demo)


def test_uniform_goals_are_seeded_and_rest_on_a_board_inside_the_region():
    first, again, other = (shelf.goal_set("uniform:200", seed=s) for s in (7, 7, 8))
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first, other)
    assert first.shape == (200, 3)
    assert np.all((first[:, 0] >= shelf.UNIFORM_X[0]) & (first[:, 0] <= shelf.UNIFORM_X[1]))
    assert np.all((first[:, 1] >= shelf.UNIFORM_Y[0]) & (first[:, 1] <= shelf.UNIFORM_Y[1]))
    heights = np.asarray(shelf.BOARD_TOPS) + shelf.CUBE_HALF
    assert np.all(np.isclose(first[:, 2:3], heights).any(axis=1))
    assert set(np.round(first[:, 2], 3)) == set(np.round(heights, 3))  # both boards are used


def test_start_and_demo_goals_are_within_every_subjects_reach():
    shoulder = np.asarray(DEFAULT_PLACEMENT.shoulder)
    points = np.vstack([shelf.START_POSITION, shelf.goal_set("demo")])
    assert np.linalg.norm(points - shoulder, axis=1).max() < HUMAN_REACH


@pytest.mark.parametrize("spec", ["nope", "uniform:", "uniform:0", "uniform:-3", "uniform:2.5", ""])
def test_bad_goal_set_specs_raise_user_error(spec):
    with pytest.raises(UserError, match="goal set"):
        shelf.goal_set(spec)


def test_parse_goal():
    np.testing.assert_allclose(shelf.parse_goal("0.47, -0.1,0.17"), [0.47, -0.1, 0.17])
    for bad in ["1,2", "1,2,3,4", "a,b,c", "", "1,nan,2", "1;2;3"]:
        with pytest.raises(UserError, match="three comma-separated numbers"):
            shelf.parse_goal(bad)


def test_importing_goals_loads_no_physics_or_learning_library():
    code = "import sys, watchdemo.envs.goals; print(sorted({'mujoco', 'torch'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_model_shelf_matches_the_geometry_constants():
    import mujoco

    from watchdemo.envs.shelf_env import MODEL_PATH

    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))

    def top_face(name: str) -> float:
        return float(model.geom(name).pos[2] + model.geom(name).size[2])

    assert top_face("board_lower") == pytest.approx(shelf.BOARD_TOPS[0])
    assert top_face("board_upper") == pytest.approx(shelf.BOARD_TOPS[1])
    top = model.geom("top")
    assert top.pos[2] - top.size[2] == pytest.approx(shelf.TOP_UNDERSIDE_Z)
    for name in ("plinth", "board_lower", "board_upper", "top", "wall_left"):
        geom = model.geom(name)
        assert geom.pos[0] - geom.size[0] == pytest.approx(shelf.SHELF_FRONT_X)
        assert geom.pos[0] + geom.size[0] == pytest.approx(shelf.SHELF_BACK_X)
    wall = model.geom("wall_left")
    assert wall.pos[1] + wall.size[1] == pytest.approx(shelf.SHELF_HALF_WIDTH)
    assert wall.size[1] * 2 == pytest.approx(shelf.PANEL_THICKNESS)
    for name, y in (("divider_lower_right", shelf.DIVIDER_Y[0]), ("divider_upper_left", shelf.DIVIDER_Y[1])):
        geom = model.geom(name)
        assert geom.pos[1] == pytest.approx(y)
        assert geom.size[1] * 2 == pytest.approx(shelf.DIVIDER_THICKNESS)
        assert geom.pos[0] - geom.size[0] == pytest.approx(shelf.DIVIDER_FRONT_X)
    assert model.geom("cube").size[0] * 2 == pytest.approx(shelf.CUBE_SIZE)


def test_goals_on_a_board_are_accepted_and_every_named_set_lies_on_one():
    for spec in ("demo", "between", "uniform:200"):
        for goal in shelf.goal_set(spec, seed=3):
            np.testing.assert_array_equal(shelf.require_on_board(goal, spec), goal)
    assert shelf.board_of(np.array([0.47, 0.0, 0.17])) == 0 and shelf.board_of(np.array([0.47, 0.0, 0.425])) == 1


@pytest.mark.parametrize("goal", [
    (0.47, 0.0, 0.30),  # between the boards, in mid-air
    (0.47, 0.0, 0.15),  # the board's top, not the cube's centre on it
    (0.30, 0.0, 0.17),  # in front of the shelf
    (0.56, 0.0, 0.17),  # behind the dividers' front
    (0.47, 0.24, 0.17),  # in the side wall
])
def test_a_goal_off_the_boards_is_refused_in_one_line_that_says_where_the_boards_are(goal):
    with pytest.raises(UserError) as error:
        shelf.require_on_board(np.array(goal), "--goal")
    message = str(error.value)
    assert "\n" not in message and "--goal" in message
    assert f"x {shelf.GOAL_X[0]:.2f}..{shelf.GOAL_X[1]:.2f}" in message and "z 0.17 or 0.42" in message


def test_a_goal_file_is_a_goal_set_with_header_and_comments_and_its_bad_line_is_named(tmp_path):
    good = tmp_path / "goals.csv"
    good.write_text("x,y,z\n0.47,0.05,0.17  # lower board\n\n# upper board next\n0.45,-0.1,0.42\n")
    np.testing.assert_allclose(shelf.goal_set(str(good)), [[0.47, 0.05, 0.17], [0.45, -0.1, 0.42]])
    bad = tmp_path / "bad.csv"
    bad.write_text("0.47,0.05,0.17\n0.47,0.05,0.9\n")
    with pytest.raises(UserError, match=r"bad.csv line 2\) is not on a reachable board"):
        shelf.goal_set(str(bad))
    (tmp_path / "empty.csv").write_text("x,y,z\n")
    with pytest.raises(UserError, match="holds no goals"):
        shelf.goal_set(str(tmp_path / "empty.csv"))
    with pytest.raises(UserError, match="cannot read goal file"):
        shelf.goal_set(str(tmp_path / "missing.csv"))
