"""The intervention task's scene (the seed paper, section V-A): clear cubes into a tray, with a person stepping in.

The UR5-class arm of the shelf env (``assets/ur5_gripper.xml``, shared) works at a table with
white cubes, a tray in front and to the right, and a black square on the robot's left (+y). A
scripted worker (:mod:`watchdemo.envs.intervention_worker`) puts the cubes in the tray; a live
controller may instead send the tool to a person's wrist, have a held cube dropped on the square,
and hand back to the worker.

:meth:`InterventionScene.step` takes a commanded tool target and a gripper command for one control
period. The target first goes through :func:`safe_target` (the workspace box and reach, a floor
above the table and, over the tray, above its walls), so no command, a person's arm inside the
table included, drives the arm into the table or the tray. The tool then approaches it with
speed and acceleration bounded: a reference point moves with a velocity that brakes in time to
stop at the target, and damped least-squares IK turns it into the arm's position-servo targets,
the gripper pointing straight down. A move that would pass through the space above the tray below
its safe height goes up, over and down instead (:func:`via_point`).

The geometry facts (table top, tray, square, cube size, the gripper's reach below the tool point)
are read from the MuJoCo model (:func:`scene_geometry`), so what a viewer draws is what collides.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np

from watchdemo.envs.ik import DampedLeastSquaresIK
from watchdemo.envs.shelf_env import ARM_JOINTS, FINGER_JOINTS, FINGER_OPEN, HOME_QPOS

MODEL_PATH = Path(__file__).with_name("assets") / "intervention.xml"
#: The home-pose IK begins from the shelf env's home (elbow up): the same arm, so the same facts.
IK_SEED_QPOS = HOME_QPOS
#: The gripper's fixed orientation for top-down picking: tool axis (z) along world -z, fingers
#: closing along world y.
TOOL_ROTATION = np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
#: Where the tool waits at reset: above the middle of the table.
HOME_POSITION = np.array([0.42, 0.0, 0.25])
#: Box the tool target is kept in (world frame, m; the floor comes from the table, see
#: :func:`safe_target`), and the largest horizontal distance from the base's axis. Pointing
#: down, this arm reaches the whole box within 0.1 mm only inside that radius (measured by
#: marching IK from home: at 0.25 m up, 0.65 m out is already 3 cm short).
WORKSPACE = (np.array([0.28, -0.40, 0.0]), np.array([0.58, 0.40, 0.25]))
REACH_RADIUS = 0.64
#: Least height of the held cube's bottom, and of the open fingertips, above what is below them.
HELD_CLEARANCE = 0.01
FINGER_CLEARANCE = 0.005
#: Extra width kept between the gripper and the tray's walls, beyond the open gripper's own.
TRAY_MARGIN = 0.01
#: How far above the tray's safe height a move over it first rises (so it arrives above it).
VIA_MARGIN = 0.005
#: A cube whose centre is this close to the tool point when the gripper closes is grasped.
GRASP_RADIUS = 0.015
#: A held cube touching the table counts as a contact only once lifted this far off it.
LIFT_OFF = 0.005
#: The velocity brakes with this fraction of ``max_accel``, leaving the rest for turning.
BRAKING_SHARE = 0.8
#: Where reset places the cubes' centres (x, y ranges): between the tray and the square, in easy
#: reach; and how far apart (centre to centre) they start.
WORK_AREA = (np.array([0.36, -0.10]), np.array([0.56, 0.20]))
CUBE_SPACING = 0.07
FINGER_CLOSED = 0.0
IK_ITERATIONS = 3


@dataclasses.dataclass(frozen=True)
class SceneGeometry:
    """The scene's geometry, world frame, metres, as the model has it.

    Attributes:
        table_height: height of the table top.
        tray_centre: centre of the tray's outer box (3,).
        tray_size: the tray's outer extents (x, y, z), floor to wall tops (3,).
        tray_inner: half extents (x, y) of the space inside the walls.
        square_centre: centre of the square on the table top (3,), z the table height.
        square_size: the square's side.
        cube_size: the cubes' edge.
        fingertip_reach: how far the fingertips reach below the tool point.
        gripper_half_width: the open gripper's largest horizontal half extent about the tool point.
    """

    table_height: float
    tray_centre: np.ndarray
    tray_size: np.ndarray
    tray_inner: np.ndarray
    square_centre: np.ndarray
    square_size: float
    cube_size: float
    fingertip_reach: float
    gripper_half_width: float

    @property
    def tray_wall_top(self) -> float:
        """Height of the tray walls' tops."""
        return float(self.tray_centre[2] + self.tray_size[2] / 2)

    def below_tool(self, holding: bool) -> float:
        """Least height of the tool point above the surface under it: the held cube's or the fingers' clearance."""
        if holding:
            return self.cube_size / 2 + HELD_CLEARANCE
        return self.fingertip_reach + FINGER_CLEARANCE

    def over_tray(self, xy: np.ndarray) -> bool:
        """Whether a tool point at ``xy`` puts the open gripper (plus a margin) over the tray's footprint."""
        reach = self.tray_size[:2] / 2 + self.gripper_half_width + TRAY_MARGIN
        return bool(np.all(np.abs(np.asarray(xy)[:2] - self.tray_centre[:2]) <= reach))

    def tray_keep_out(self) -> tuple[np.ndarray, np.ndarray]:
        """Corners (x, y) of the footprint :meth:`over_tray` tests."""
        reach = self.tray_size[:2] / 2 + self.gripper_half_width + TRAY_MARGIN
        return self.tray_centre[:2] - reach, self.tray_centre[:2] + reach

    def floor(self, xy: np.ndarray, holding: bool) -> float:
        """Least height of the tool point at ``xy``: above the table, and above the tray walls over the tray."""
        surface = self.tray_wall_top if self.over_tray(xy) else self.table_height
        return surface + self.below_tool(holding)


def scene_geometry(model: mujoco.MjModel) -> SceneGeometry:
    """Read the scene's geometry from the intervention model (see :class:`SceneGeometry`)."""
    table = model.geom("table")
    tray_geoms = np.flatnonzero(model.geom_bodyid == model.body("tray").id)
    tray_origin = model.body("tray").pos
    low = np.min([model.geom_pos[g] - model.geom_size[g] for g in tray_geoms], axis=0) + tray_origin
    high = np.max([model.geom_pos[g] + model.geom_size[g] for g in tray_geoms], axis=0) + tray_origin
    wall = model.geom("tray_wall_front")
    side_wall = model.geom("tray_wall_left")
    inner = np.array([(high - low)[0] / 2 - 2 * wall.size[0], (high - low)[1] / 2 - 2 * side_wall.size[1]])
    square = model.geom("square")
    finger_body, finger_geom = model.body("finger_left"), model.geom("finger_left")
    tool_z = model.site("tool").pos[2]
    finger_travel = model.jnt_range[model.joint("finger_left").id, 1]
    table_height = float(table.pos[2] + table.size[2])
    return SceneGeometry(
        table_height=table_height,
        tray_centre=(low + high) / 2,
        tray_size=high - low,
        tray_inner=inner,
        square_centre=np.array([square.pos[0], square.pos[1], table_height]),
        square_size=float(2 * square.size[0]),
        cube_size=float(2 * model.geom("cube0").size[0]),
        fingertip_reach=float(finger_body.pos[2] + finger_geom.size[2] - tool_z),
        gripper_half_width=float(abs(finger_body.pos[1]) + finger_geom.size[1] + finger_travel),
    )


def safe_target(target: np.ndarray, holding: bool, geometry: SceneGeometry) -> np.ndarray:
    """The nearest safe tool target to ``target``: what :meth:`InterventionScene.step` approaches.

    1. Inside the workspace box, and within :data:`REACH_RADIUS` of the base's axis.
    2. No lower than :meth:`SceneGeometry.floor`: the held cube's bottom (or, empty, the
       fingertips) clear of the table, and of the tray's walls over the tray's footprint widened
       by the open gripper.
    """
    safe = np.clip(np.asarray(target, dtype=float).reshape(3), *WORKSPACE)
    radius = float(np.hypot(safe[0], safe[1]))
    if radius > REACH_RADIUS:
        safe[:2] *= REACH_RADIUS / radius
        safe[:2] = np.clip(safe[:2], WORKSPACE[0][:2], WORKSPACE[1][:2])
    safe[2] = max(safe[2], geometry.floor(safe[:2], holding))
    return safe


def segment_meets_box(start: np.ndarray, end: np.ndarray, low: np.ndarray, high: np.ndarray) -> bool:
    """Whether the 2-D segment from ``start`` to ``end`` touches the box ``[low, high]`` (Liang-Barsky clipping)."""
    t0, t1 = 0.0, 1.0
    delta = end - start
    for axis in range(2):
        if abs(delta[axis]) < 1e-12:
            if not low[axis] <= start[axis] <= high[axis]:
                return False
            continue
        ta, tb = sorted(((low[axis] - start[axis]) / delta[axis], (high[axis] - start[axis]) / delta[axis]))
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return False
    return True


def via_point(position: np.ndarray, goal: np.ndarray, holding: bool, geometry: SceneGeometry) -> np.ndarray:
    """Where to head from ``position`` for ``goal``: the goal, unless the way passes low over the tray.

    Such a way goes up, over and down: rise on the spot to the tray's safe height (plus
    :data:`VIA_MARGIN`), then across at that height until past the tray, then to the goal.
    """
    height = geometry.tray_wall_top + geometry.below_tool(holding)
    low, high = geometry.tray_keep_out()
    if min(position[2], goal[2]) >= height or not segment_meets_box(position[:2], goal[:2], low, high):
        return goal
    if position[2] < height:
        return np.array([position[0], position[1], height + VIA_MARGIN])
    return np.array([goal[0], goal[1], position[2]])


def bounded_step(
    position: np.ndarray, velocity: np.ndarray, aim: np.ndarray, max_speed: float, max_accel: float, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """One step of a point heading for ``aim`` with its speed and acceleration bounded.

    The wanted velocity points at ``aim`` with the speed that can still brake to a stop there
    (``sqrt(2 a d)``, with :data:`BRAKING_SHARE` of ``max_accel``), at most ``max_speed`` and no
    more than one step's travel; the velocity changes towards it by at most ``max_accel * dt``.
    Returns the new position and velocity.
    """
    offset = aim - position
    distance = float(np.linalg.norm(offset))
    wanted = np.zeros(3)
    if distance > 1e-9:
        speed = min(max_speed, np.sqrt(2 * BRAKING_SHARE * max_accel * distance), distance / dt)
        wanted = offset / distance * speed
    # never faster down than can still stop at the floor (the lower of the aim and where the reference is)
    floor = min(aim[2], position[2])
    wanted[2] = max(wanted[2], -np.sqrt(2 * BRAKING_SHARE * max_accel * max(position[2] - floor, 0.0)))
    if np.allclose(aim[:2], position[:2]):
        change = _brake_across_first(wanted - velocity, max_accel * dt)
    elif velocity[2] < 0 < wanted[2] - velocity[2]:
        change = _brake_down_first(wanted - velocity, max_accel * dt)
    else:
        change = _clip_norm(wanted - velocity, max_accel * dt)
    velocity = velocity + change
    return position + velocity * dt, velocity


def _clip_norm(vector: np.ndarray, limit: float) -> np.ndarray:
    norm = float(np.linalg.norm(vector))
    return vector * (limit / norm) if norm > limit else vector


def _brake_across_first(change: np.ndarray, limit: float) -> np.ndarray:
    """A velocity change for rising on the spot: the horizontal braking gets :data:`BRAKING_SHARE` of the limit.

    So a point that was braking towards a target beside the tray still stops before the tray
    when it is sent up instead (sharing the budget with the climb, it slid on into the tray's space).
    """
    across = _clip_norm(change[:2], BRAKING_SHARE * limit)
    room = float(np.sqrt(max(limit**2 - float(across @ across), 0.0)))
    return np.array([across[0], across[1], np.clip(change[2], -room, room)])


def _brake_down_first(change: np.ndarray, limit: float) -> np.ndarray:
    """A velocity change that slows a descent: the vertical braking gets :data:`BRAKING_SHARE` of the limit.

    So a point braking down onto the floor and sent sideways still stops at the floor (sharing
    the budget with the turn, it sank 6 mm below it in the fuzz test).
    """
    up = min(change[2], BRAKING_SHARE * limit)
    across = _clip_norm(change[:2], float(np.sqrt(limit**2 - up**2)))
    return np.array([across[0], across[1], up])


class InterventionScene:
    """The intervention task's table, cubes, tray and square, and the arm that works there (see the module docstring).

    Args:
        control_hz: control rate (:meth:`step` runs ``1 / control_hz`` s of physics).
        max_speed: the tool's top speed, m/s.
        max_accel: the tool's top acceleration, m/s^2.
        seed: seed of the cube placement at reset.
    """

    def __init__(
        self, control_hz: float = 50.0, max_speed: float = 0.4, max_accel: float = 2.0, seed: int | None = None
    ) -> None:
        if max_speed <= 0 or max_accel <= 0:
            raise ValueError(f"max_speed and max_accel must be positive, not {max_speed} and {max_accel}")
        self.model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
        self.data = mujoco.MjData(self.model)
        self.dt = 1.0 / control_hz
        self._substeps = round(self.dt / self.model.opt.timestep)
        if self._substeps < 1 or abs(self._substeps * self.model.opt.timestep - self.dt) > 1e-9:
            raise ValueError(
                f"control_hz {control_hz} must divide the physics rate {1 / self.model.opt.timestep:g} Hz"
            )
        self.max_speed, self.max_accel = max_speed, max_accel
        self.geometry = scene_geometry(self.model)
        self.cube_count = sum(1 for b in range(self.model.nbody) if self.model.body(b).name.startswith("cube"))
        self.ik = DampedLeastSquaresIK(self.model, "tool", ARM_JOINTS)
        self._arm_qpos = self.ik.qpos_index
        self._finger_ctrl = np.array([self.model.actuator(j).id for j in FINGER_JOINTS])
        self._tool_site = self.model.site("tool").id
        self._gripper_body = self.model.body("gripper").id
        self._cube_qpos = np.array([self.model.jnt_qposadr[self.model.joint(f"cube{i}").id] for i in range(self.cube_count)])
        self._cube_geoms = np.array([self.model.geom(f"cube{i}").id for i in range(self.cube_count)])
        self._grasps = np.array([self.model.equality(f"grasp{i}").id for i in range(self.cube_count)])
        self._arm_geoms = self.model.geom_contype == 4
        self._table_geom = self.model.geom("table").id
        self._tray_geoms = self.model.geom_bodyid == self.model.body("tray").id
        self._home_qpos = self._solve(HOME_POSITION)
        self._rng = np.random.default_rng(seed)
        self.reset()

    # -- the loop -------------------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> None:
        """Cubes at random non-overlapping places in the work area, the tool at home, the gripper open."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        data.qpos[self._arm_qpos] = self._home_qpos
        data.ctrl[: len(ARM_JOINTS)] = self._home_qpos
        data.ctrl[self._finger_ctrl] = FINGER_OPEN
        data.qpos[self.model.jnt_qposadr[self.model.joint("finger_left").id]] = FINGER_OPEN
        data.qpos[self.model.jnt_qposadr[self.model.joint("finger_right").id]] = FINGER_OPEN
        data.eq_active[self._grasps] = 0
        for address, xy in zip(self._cube_qpos, self._cube_places(), strict=True):
            data.qpos[address : address + 7] = [*xy, self.geometry.table_height + self.geometry.cube_size / 2, 1, 0, 0, 0]
        mujoco.mj_forward(model, data)
        self._q_cmd = self._home_qpos.copy()
        self._reference = self.tool_position
        self._reference_velocity = np.zeros(3)
        self._held: int | None = None
        self._gripping = False
        self._lifted = False
        self._contacts = 0
        self._last_tool = self.tool_position
        self._tool_velocity = np.zeros(3)

    def step(self, target: np.ndarray, grip: bool, speed: float | None = None) -> None:
        """One control period: head for the made-safe ``target``; close (``grip``) or open the gripper.

        ``speed`` caps the tool's speed below ``max_speed`` for this step (a slower mode of work).
        """
        self._grip(bool(grip))
        holding = self._held is not None
        goal = self.safe_target(target, holding)
        aim = via_point(self._reference, goal, holding, self.geometry)
        top = self.max_speed if speed is None else min(speed, self.max_speed)
        self._reference, self._reference_velocity = bounded_step(
            self._reference, self._reference_velocity, aim, top, self.max_accel, self.dt
        )
        self._q_cmd, _ = self.ik.solve(self._q_cmd, self._reference, TOOL_ROTATION, iterations=IK_ITERATIONS)
        self.data.ctrl[: len(ARM_JOINTS)] = self._q_cmd
        for _ in range(self._substeps):
            mujoco.mj_step(self.model, self.data)
            self._contacts += self._obstacle_touched()
        tool = self.tool_position
        self._tool_velocity = (tool - self._last_tool) / self.dt
        self._last_tool = tool

    def safe_target(self, target: np.ndarray, holding: bool) -> np.ndarray:
        """:func:`safe_target` with this scene's geometry."""
        return safe_target(target, holding, self.geometry)

    # -- state ----------------------------------------------------------------------------------

    @property
    def tool_position(self) -> np.ndarray:
        """The tool point (between the fingertips, a held cube's centre), world frame."""
        return self.data.site_xpos[self._tool_site].copy()

    @property
    def tool_velocity(self) -> np.ndarray:
        """The tool point's velocity over the last control period, m/s."""
        return self._tool_velocity.copy()

    @property
    def cube_positions(self) -> np.ndarray:
        """The cubes' centres ``(N, 3)``, world frame."""
        return np.array([self.data.qpos[a : a + 3] for a in self._cube_qpos])

    @property
    def held(self) -> int | None:
        """Index of the cube the gripper holds, or None."""
        return self._held

    @property
    def in_tray(self) -> np.ndarray:
        """``(N,)`` whether each cube (not held) is inside the tray's walls, below a cube's height above them."""
        g = self.geometry
        cubes = self.cube_positions
        inside = np.all(np.abs(cubes[:, :2] - g.tray_centre[:2]) < g.tray_inner, axis=1)
        low = cubes[:, 2] < g.tray_wall_top + g.cube_size
        result = inside & low
        if self._held is not None:
            result[self._held] = False
        return result

    @property
    def on_square(self) -> np.ndarray:
        """``(N,)`` whether each cube (not held) has its centre over the square, resting on the table."""
        g = self.geometry
        cubes = self.cube_positions
        over = np.all(np.abs(cubes[:, :2] - g.square_centre[:2]) <= g.square_size / 2, axis=1)
        result = over & (cubes[:, 2] < g.table_height + g.cube_size)
        if self._held is not None:
            result[self._held] = False
        return result

    @property
    def square_centre(self) -> np.ndarray:
        return self.geometry.square_centre.copy()

    @property
    def square_size(self) -> float:
        return self.geometry.square_size

    @property
    def tray_centre(self) -> np.ndarray:
        return self.geometry.tray_centre.copy()

    @property
    def tray_size(self) -> np.ndarray:
        return self.geometry.tray_size.copy()

    @property
    def table_height(self) -> float:
        return self.geometry.table_height

    @property
    def time_s(self) -> float:
        """Simulated time since reset, s."""
        return float(self.data.time)

    @property
    def contacts_with_obstacles(self) -> int:
        """Physics steps since reset in which the arm, or the held cube, touched the table or the tray."""
        return self._contacts

    def distance_to_square_cm(self, index: int) -> float:
        """Horizontal distance of cube ``index``'s centre from the square's centre, cm."""
        offset = self.cube_positions[index, :2] - self.geometry.square_centre[:2]
        return float(100 * np.linalg.norm(offset))

    # -- internals ------------------------------------------------------------------------------

    def _solve(self, position: np.ndarray) -> np.ndarray:
        q, error = self.ik.solve(IK_SEED_QPOS, position, TOOL_ROTATION, iterations=500, tolerance=1e-10)
        if error > 1e-4:
            raise ValueError(f"home {position.tolist()} is out of the arm's reach ({error:.3f} m off)")
        return q

    def _cube_places(self) -> list[np.ndarray]:
        """Random cube centres (x, y) in the work area, at least :data:`CUBE_SPACING` apart."""
        places: list[np.ndarray] = []
        while len(places) < self.cube_count:
            xy = self._rng.uniform(WORK_AREA[0], WORK_AREA[1])
            if all(np.linalg.norm(xy - other) >= CUBE_SPACING for other in places):
                places.append(xy)
        return places

    def _grip(self, grip: bool) -> None:
        """Close or open the gripper; closing with a cube within :data:`GRASP_RADIUS` of the tool point grasps it."""
        if grip and not self._gripping:
            distances = np.linalg.norm(self.cube_positions - self.tool_position, axis=1)
            nearest = int(np.argmin(distances))
            if distances[nearest] <= GRASP_RADIUS:
                self._held, self._lifted = nearest, False
                self._attach(nearest)
        elif not grip and self._held is not None:
            self.data.eq_active[self._grasps[self._held]] = 0
            self._held = None
        self._gripping = grip
        self.data.ctrl[self._finger_ctrl] = FINGER_CLOSED if grip else FINGER_OPEN

    def _attach(self, index: int) -> None:
        """Weld cube ``index`` to the gripper: its centre drawn to the tool point, turned as it lies now.

        Keeping the cube's present turn relative to the gripper (rather than the weld's fixed
        one) spares it a half-turn flip as it is lifted, which dug its corners into the table.
        """
        gripper_inverse = np.zeros(4)
        mujoco.mju_negQuat(gripper_inverse, self.data.xquat[self._gripper_body])
        relative = np.zeros(4)
        cube_body = self.model.geom_bodyid[self._cube_geoms[index]]
        mujoco.mju_mulQuat(relative, gripper_inverse, self.data.xquat[cube_body])
        self.model.eq_data[self._grasps[index], 6:10] = relative
        self.data.eq_active[self._grasps[index]] = 1

    def _obstacle_touched(self) -> bool:
        """Whether the arm touches the table or the tray, or the held cube the tray or (once lifted) the table.

        The contacts are those ``mj_step`` found before integrating, so the held cube's lift-off is
        judged after them, from the state the next step's contacts come from.
        """
        touched = self._contacts_now()
        if self._held is not None and not self._lifted:
            bottom = self.data.qpos[self._cube_qpos[self._held] + 2] - self.geometry.cube_size / 2
            self._lifted = bottom > self.geometry.table_height + LIFT_OFF
        return touched

    def _contacts_now(self) -> bool:
        data = self.data
        if data.ncon == 0:
            return False
        geoms = data.contact.geom[: data.ncon]
        obstacle = self._tray_geoms[geoms] | (geoms == self._table_geom)
        if (self._arm_geoms[geoms].any(axis=1) & obstacle.any(axis=1)).any():
            return True
        if self._held is None:
            return False
        held = (geoms == self._cube_geoms[self._held]).any(axis=1)
        on_tray = held & self._tray_geoms[geoms].any(axis=1)
        on_table = held & (geoms == self._table_geom).any(axis=1) & self._lifted
        return bool((on_tray | on_table).any())
