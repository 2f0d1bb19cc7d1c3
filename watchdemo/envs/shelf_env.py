"""The goal-conditioned shelf-placement env: a UR5-class arm places a held cube on a shelf.

The arm holds a cube at the start position; an episode asks it to put the cube on a board of the
shelf at a goal position. The straight line from the start to most goals runs into a board's front
edge or underside; a lift-and-reach arc clears them.

* Actions, ``Box(-1, 1, (4,))``: the tool point's velocity ``(vx, vy, vz)`` as a fraction of
  ``max_speed``, and a release command (``> 0`` opens the gripper; irreversible). The gripper's
  orientation stays fixed, pointing forward (+x) so the cube goes in through a compartment's open
  front. Each control step sets a tool target one step's travel from the measured tool point, and
  damped least-squares IK (seeded with the measured joints) turns it into joint-position targets
  for the arm's position servos: the arm goes where it is sent and never winds up against an
  obstacle. After release the arm holds still and the episode runs on.
* Observations, a ``Dict``: ``observation`` (11,) = tool position (3), tool velocity (3), cube
  velocity (3), released flag (1), elapsed fraction of the episode (1); ``achieved_goal`` (3) =
  the cube's centre; ``desired_goal`` (3) = the goal. :func:`make_env` flattens them for learners
  (``gymnasium.wrappers.FlattenObservation``: achieved_goal, desired_goal, observation, 17 values).
* Fixed horizon, no early termination (``truncated`` at the horizon only), so every episode has
  the same length, as ``imitation``'s adversarial trainers want. Defaults: 10 Hz control, 40
  steps (4 s), 0.5 m/s top speed.
* ``info``: ``is_success``, ``placement_error`` (m, cube centre to goal), ``collision`` (sticky:
  the arm or the cube struck the shelf before release), ``released``.
* Success: released, the cube at rest on the target board (height within 1 cm of the goal's),
  within 2 cm of the goal, and no collision before release.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from watchdemo.envs import goals as shelf
from watchdemo.envs.ik import DampedLeastSquaresIK
from watchdemo.envs.observation import OBSERVATION_SIZE

MODEL_PATH = Path(__file__).with_name("assets") / "shelf_place.xml"
ARM_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
FINGER_JOINTS = ("finger_left", "finger_right")
#: Joint positions the start-pose IK begins from: elbow up, the wrist behind and above the tool.
HOME_QPOS = np.array([-2.47, -1.43, 2.45, -1.02, 2.25, -1.57])
#: The gripper's fixed orientation: tool axis (z) along world +x, fingers closing along world y.
TOOL_ROTATION = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
#: Box the tool target is kept in (world frame, metres): above the table, and in front of
#: x = 0.31, behind which the wrist passes over the base (the UR5's shoulder singularity).
WORKSPACE = (np.array([0.31, -0.45, 0.03]), np.array([0.75, 0.45, 0.75]))
FINGER_OPEN = 0.015
SUCCESS_DISTANCE = 0.02
SUCCESS_HEIGHT = 0.01
REST_SPEED = 0.05
#: Contacts are checked this many times per control step, so brief touches are not missed.
CONTACT_CHECKS = 4
#: Action noise (std, in action units: 0.1 is 5 mm of tool travel per step) and start jitter (m,
#: per axis) of the perturbed setting. The noise is sized so that the closed-loop scripted expert
#: still places about nine cubes in ten (``experiments/bench_env.py``): any larger and the task's
#: centimetre clearances defeat every controller, and robustness can no longer be compared.
PERTURB_ACTION_NOISE = 0.1
PERTURB_START_JITTER = 0.05


class ShelfPlaceEnv(gym.Env):
    """Place a held cube on a shelf at a goal position (see the module docstring).

    Args:
        goals: goal set sampled at reset when no goal is given: ``demo``, ``between`` or ``uniform:N``.
        goal_seed: seed of a ``uniform:N`` draw (the set is fixed for the env's lifetime).
        reward_type: ``"dense"`` (minus the cube's distance to the goal) or ``"sparse"``
            (-1 unless within 2 cm, else 0).
        horizon: control steps per episode.
        control_hz: control rate.
        max_speed: tool speed at action magnitude 1, m/s.
        action_noise: std of Gaussian noise added to the velocity part of each action.
        start_jitter: the start is moved uniformly within this many metres per axis at each reset.
        render_mode: ``"rgb_array"`` (offscreen) or ``"human"`` (a window, where a display exists).
        width: rendered image width.
        height: rendered image height.
        camera: the model camera ``rgb_array`` renders from (``scene`` or ``left``).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        goals: str = "uniform:50",
        goal_seed: int | None = 0,
        reward_type: str = "dense",
        horizon: int = 40,
        control_hz: float = 10.0,
        max_speed: float = 0.5,
        action_noise: float = 0.0,
        start_jitter: float = 0.0,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        camera: str = "scene",
    ) -> None:
        if reward_type not in ("dense", "sparse"):
            raise ValueError(f"reward_type must be 'dense' or 'sparse', not {reward_type!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, not {render_mode!r}")
        self.goals = shelf.goal_set(goals, seed=goal_seed)
        self.reward_type = reward_type
        self.horizon = horizon
        self.dt = 1.0 / control_hz
        self.max_speed = max_speed
        self.step_length = max_speed * self.dt
        self.action_noise = action_noise
        self.start_jitter = start_jitter
        self.render_mode = render_mode
        self.width, self.height, self.camera = width, height, camera
        self.metadata = {**self.metadata, "render_fps": control_hz}

        self.model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
        self.data = mujoco.MjData(self.model)
        substeps = round(self.dt / self.model.opt.timestep)
        if substeps % CONTACT_CHECKS:
            raise ValueError(f"control period must be a multiple of {CONTACT_CHECKS} physics steps")
        self._substeps_per_check = substeps // CONTACT_CHECKS
        self.ik = DampedLeastSquaresIK(self.model, "tool", ARM_JOINTS)
        self._arm_qpos = self.ik.qpos_index
        self._finger_qpos = np.array([self.model.jnt_qposadr[self.model.joint(j).id] for j in FINGER_JOINTS])
        self._cube_qpos = self.model.jnt_qposadr[self.model.joint("cube").id]
        self._cube_qvel = self.model.jnt_dofadr[self.model.joint("cube").id]
        self._tool_site = self.model.site("tool").id
        self._goal_site = self.model.site("goal").id
        self._gripper_body = self.model.body("gripper").id
        self._grasp = self.model.equality("grasp").id
        self._cube_geom = self.model.geom("cube").id
        self._shelf_geoms = self.model.geom_bodyid == self.model.body("shelf").id
        self._arm_geoms = self.model.geom_contype == 4
        self._default_start_qpos = self._solve_start(shelf.START_POSITION, HOME_QPOS)

        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        far = np.full(3, 2.0, dtype=np.float32)
        self.observation_space = spaces.Dict(
            {
                "observation": spaces.Box(-10.0, 10.0, shape=(OBSERVATION_SIZE,), dtype=np.float32),
                "achieved_goal": spaces.Box(-far, far, dtype=np.float32),
                "desired_goal": spaces.Box(-far, far, dtype=np.float32),
            }
        )
        self._renderer: mujoco.Renderer | None = None
        self._viewer: Any = None
        self.goal = self.goals[0].copy()
        self._steps = 0
        self._released = False
        self._collision = False

    # -- the goal-conditioned interface -------------------------------------------------------

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray:
        """Reward of achieved vs desired goals, vectorised over leading axes (``info`` is unused)."""
        distance = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
        if self.reward_type == "sparse":
            return -(distance > SUCCESS_DISTANCE).astype(np.float32)
        return -distance.astype(np.float32)

    # -- gymnasium API ------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode with the cube held at the start position.

        Options:
            goal: ``(3,)`` goal for this episode (else one drawn from the env's goal set).
            start: ``(3,)`` start tool/cube position (else the default start, jittered if asked).
        """
        super().reset(seed=seed)
        options = options or {}
        if options.get("goal") is not None:
            self.goal = np.asarray(options["goal"], dtype=float).reshape(3)
        else:
            self.goal = self.goals[self.np_random.integers(len(self.goals))].copy()
        if options.get("start") is not None:
            start = np.asarray(options["start"], dtype=float).reshape(3)
            q_start = self._solve_start(start, self._default_start_qpos)
        elif self.start_jitter > 0:
            start = shelf.START_POSITION + self.np_random.uniform(-self.start_jitter, self.start_jitter, 3)
            q_start = self._solve_start(start, self._default_start_qpos)
        else:
            q_start = self._default_start_qpos

        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        data.qpos[self._arm_qpos] = q_start
        data.ctrl[: len(ARM_JOINTS)] = q_start
        mujoco.mj_kinematics(model, data)
        data.qpos[self._cube_qpos : self._cube_qpos + 3] = data.site_xpos[self._tool_site]
        data.qpos[self._cube_qpos + 3 : self._cube_qpos + 7] = data.xquat[self._gripper_body]
        data.eq_active[self._grasp] = 1
        model.site_pos[self._goal_site] = self.goal
        mujoco.mj_forward(model, data)

        self._steps = 0
        self._released = False
        self._collision = False
        if self.render_mode == "human":
            self.render()
        return self._observation(), self._info()

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Apply one control step (``1 / control_hz`` seconds of physics)."""
        action = np.clip(np.asarray(action, dtype=float).reshape(4), -1.0, 1.0)
        if self.action_noise > 0:
            noise = self.np_random.normal(0.0, self.action_noise, 3)
            action[:3] = np.clip(action[:3] + noise, -1.0, 1.0)
        if not self._released:
            if action[3] > 0:
                self._release()
            else:
                self._move_target(action[:3] * self.step_length)
        for _ in range(CONTACT_CHECKS):
            mujoco.mj_step(self.model, self.data, nstep=self._substeps_per_check)
            if not self._released and not self._collision:
                self._collision = self._shelf_struck()
        self._steps += 1
        obs, info = self._observation(), self._info()
        reward = float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
        if self.render_mode == "human":
            self.render()
        return obs, reward, False, self._steps >= self.horizon, info

    def render(self) -> np.ndarray | None:
        """An RGB image ``(height, width, 3)`` for ``rgb_array``; update the window for ``human``."""
        if self.render_mode == "human":
            if self._viewer is None:
                import mujoco.viewer as mujoco_viewer

                self._viewer = mujoco_viewer.launch_passive(self.model, self.data)
            self._viewer.sync()
            return None
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                self._renderer = mujoco.Renderer(self.model, self.height, self.width)
            self._renderer.update_scene(self.data, camera=self.camera)
            return self._renderer.render()
        return None

    def close(self) -> None:
        """Release the renderer and the window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    # -- state the scripted controllers and the demo replay use ---------------------------------

    @property
    def tool_position(self) -> np.ndarray:
        """The tool point (the held cube's centre), world frame."""
        return self.data.site_xpos[self._tool_site].copy()

    @property
    def cube_position(self) -> np.ndarray:
        """The cube's centre, world frame."""
        return self.data.qpos[self._cube_qpos : self._cube_qpos + 3].copy()

    @property
    def released(self) -> bool:
        """Whether the gripper has let go of the cube this episode."""
        return self._released

    # -- internals ------------------------------------------------------------------------------

    def _solve_start(self, start: np.ndarray, q_seed: np.ndarray) -> np.ndarray:
        q, error = self.ik.solve(q_seed, start, TOOL_ROTATION, iterations=200, tolerance=1e-9)
        if error > 1e-3:
            raise ValueError(f"start {np.round(start, 3).tolist()} is out of the arm's reach ({error:.3f} m off)")
        return q

    def _move_target(self, displacement: np.ndarray) -> None:
        target = np.clip(self.data.site_xpos[self._tool_site] + displacement, *WORKSPACE)
        q_cmd, _ = self.ik.solve(self.data.qpos[self._arm_qpos], target, TOOL_ROTATION)
        self.data.ctrl[: len(ARM_JOINTS)] = q_cmd

    def _release(self) -> None:
        self._released = True
        self.data.eq_active[self._grasp] = 0
        self.data.ctrl[len(ARM_JOINTS) :] = FINGER_OPEN

    def _shelf_struck(self) -> bool:
        """Whether the arm touches the shelf, or the cube touches it other than resting on top of it."""
        data = self.data
        if data.ncon == 0:
            return False
        geoms = data.contact.geom
        if self._arm_geoms[geoms].any():
            return True
        cube_on_shelf = (geoms == self._cube_geom).any(axis=1) & self._shelf_geoms[geoms].any(axis=1)
        if not cube_on_shelf.any():
            return False
        resting = (np.abs(data.contact.frame[:, 2]) > 0.9) & (data.contact.pos[:, 2] < self.cube_position[2])
        return bool((cube_on_shelf & ~resting).any())

    def _observation(self) -> dict[str, np.ndarray]:
        data = self.data
        tool_velocity = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, data, mujoco.mjtObj.mjOBJ_SITE, self._tool_site, tool_velocity, 0)
        cube_velocity = data.qvel[self._cube_qvel : self._cube_qvel + 3]
        observation = np.concatenate(
            [
                data.site_xpos[self._tool_site],
                tool_velocity[3:],
                cube_velocity,
                [float(self._released), self._steps / self.horizon],
            ]
        )
        return {
            "observation": observation.astype(np.float32),
            "achieved_goal": self.cube_position.astype(np.float32),
            "desired_goal": self.goal.astype(np.float32),
        }

    def _info(self) -> dict[str, Any]:
        cube = self.cube_position
        error = float(np.linalg.norm(cube - self.goal))
        speed = float(np.linalg.norm(self.data.qvel[self._cube_qvel : self._cube_qvel + 3]))
        success = (
            self._released
            and not self._collision
            and error < SUCCESS_DISTANCE
            and abs(cube[2] - self.goal[2]) < SUCCESS_HEIGHT
            and speed < REST_SPEED
        )
        return {
            "is_success": bool(success),
            "placement_error": error,
            "collision": self._collision,
            "released": self._released,
        }


class SometimesPerturbed(gym.Wrapper):
    """At each reset, the perturbed setting (as :func:`make_env`'s ``perturb``) with probability ``share``.

    For training: a policy that has met action noise and moved starts learns to recover from them,
    while the other episodes stay clean. The draw uses the env's own seeded generator.
    """

    def __init__(self, env: gym.Env, share: float):
        super().__init__(env)
        if not 0.0 <= share <= 1.0:
            raise ValueError(f"share must be in [0, 1], not {share}")
        self.share = share

    def reset(self, **kwargs: Any):
        inner = self.env.unwrapped
        if kwargs.get("seed") is not None:
            inner.np_random, _ = gym.utils.seeding.np_random(kwargs["seed"])  # seed the draw as reset would
            kwargs = {**kwargs, "seed": None}
        perturbed = bool(inner.np_random.random() < self.share)
        inner.action_noise = PERTURB_ACTION_NOISE if perturbed else 0.0
        inner.start_jitter = PERTURB_START_JITTER if perturbed else 0.0
        return self.env.reset(**kwargs)


def make_env(
    goals: str = "uniform:50",
    seed: int | None = 0,
    flatten: bool = True,
    perturb: bool = False,
    perturb_share: float = 0.0,
    **kwargs: Any,
) -> gym.Env:
    """Build the shelf-placement env as the learners use it.

    Args:
        goals: the goal set reset draws from (``demo``, ``between``, ``uniform:N``).
        seed: seed of the ``uniform:N`` goal draw (resets are seeded by the caller, as usual).
        flatten: flatten the Dict observation into one vector (achieved_goal, desired_goal,
            observation) for learners.
        perturb: the perturbed setting: action noise :data:`PERTURB_ACTION_NOISE` and start
            jitter :data:`PERTURB_START_JITTER`.
        perturb_share: instead, that setting in this share of the episodes (:class:`SometimesPerturbed`).
        kwargs: further :class:`ShelfPlaceEnv` arguments (``reward_type``, ``render_mode``, ...).
    """
    if perturb:
        kwargs = {"action_noise": PERTURB_ACTION_NOISE, "start_jitter": PERTURB_START_JITTER, **kwargs}
    env = gym.make("watchdemo/ShelfPlace-v0", goals=goals, goal_seed=seed, **kwargs)
    if perturb_share > 0:
        env = SometimesPerturbed(env, perturb_share)
    if flatten:
        env = gym.wrappers.FlattenObservation(env)
    return env
