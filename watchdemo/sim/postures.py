"""A second motion style: arm postures drawn like those of the people the seed authors recorded.

The project's own natural motion (:func:`watchdemo.sim.virtual_human.add_random_motion`, style
``"reaching"``) sends the hand to places and lets the elbow and forearm follow by posture rules; its
upper arm hangs about 55 degrees below horizontal on average. The people in the authors'
motion-capture recordings held their arms far higher. The one public description of how they were
posed is the target statistics stored with the authors' models (``recorded_postures.json``, both
collections, unchanged): the mean and standard deviation of each number of each segment's
calibrated 6-D rotation. A segment's bone direction is the first column of its rotation, negated
(their left-arm bone axis is ``-X``), so those statistics give the mean and spread of every
component of the upper arm's and the forearm's direction. The second columns carry the roll about
the bone in their motion-capture segment frames, a convention of theirs, and are not used.

This style (``"recorded"``) draws postures in that space, in three steps:

1. Read the recorded direction statistics into our body frame (:func:`recorded_directions`).
2. Weigh a large pool of postures (:func:`posture_pool`: hands anywhere in reach, the elbow by the
   reaching style's posture rule with a wider scatter) so that the weighted directions have exactly
   the recorded means and standard deviations and are otherwise as spread as the pool allows: the
   maximum-entropy distribution under those moments (:func:`fit_posture_prior`, exponential
   tilting; its dual is a smooth convex problem of 10 numbers that BFGS solves in under a second).
3. Move between drawn postures in joint space with minimum-jerk profiles
   (:func:`add_recorded_posture_motion`): interpolated joint angles, not hand paths, so the style
   differs from the reaching one in how it moves as well as where.

Only the marginal statistics are public, not how the two segments' directions go together. The pool
keeps the coupling people show (for a hand position, the elbow's height is nearly fixed: see
:func:`watchdemo.sim.virtual_human.natural_swivel`). Measured while developing: normal draws per
segment, normalised and rejected when infeasible, could not be moment-matched (the kept share fell
under 1% and the fit oscillated); a pool of independent joint angles could, but its segments are
then unrelated and no model, the authors' included (20 cm), can tell the upper arm from the watch.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from pathlib import Path

import numpy as np

from scipy.optimize import minimize
from scipy.special import logsumexp, softmax

from watchdemo.core.kinematics import (
    JOINT_LIMITS,
    arm_positions,
    joint_rotations,
    joints_from_rotations,
    segment_rotation,
    swivel_ik,
)
from watchdemo.core.rotations import rot_y
from watchdemo.sim.virtual_human import (
    DELIBERATE_TWIST_SHARE,
    MotionBuilder,
    Phase,
    deliberate_twist,
    inside_body,
    natural_twist,
    typical_swivel,
)

#: The authors' target statistics of both collections, as stored with their models.
STATISTICS_FILE = Path(__file__).with_name("recorded_postures.json")
#: The authors' collections in that file: B (68 recordings, with their 2023-12 model), A (28, 2024-06).
COLLECTIONS = ("A", "B")
#: Their left-handed body axes (X right, Y up, Z forward) in ours (x forward, y left, z up).
THEIR_AXES = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
#: Arm lengths of the posture pool (a typical adult; each subject moves with their own).
TYPICAL_LENGTHS_M = (0.30, 0.25)
#: Postures in the pool before those an arm cannot take are dropped.
POOL_SIZE = 200_000
#: Scatter of the pool's elbows about the posture rule's. The rule's own (the reaching style's
#: 5-degree per-move scatter and 6-degree habit) cannot give the recorded statistics: tilted to
#: them, the pool's weight sits on 46-95 postures; with 20 degrees, on 3,500-4,000 (effective sample
#: size, measured while developing). The recordings' people swing their elbows more than the rule.
POOL_SWIVEL_STD_DEG = 20.0


@dataclasses.dataclass(frozen=True)
class DirectionStatistics:
    """Per-component mean and standard deviation of the unit bone directions, body frame."""

    upper_mean: np.ndarray
    upper_std: np.ndarray
    lower_mean: np.ndarray
    lower_std: np.ndarray

    def as_dict(self) -> dict[str, list[float]]:
        return {name: np.round(value, 4).tolist() for name, value in dataclasses.asdict(self).items()}


def recorded_directions(collection: str) -> DirectionStatistics:
    """Step 1: the bone-direction statistics of one of the authors' collections (``"A"`` or ``"B"``)."""
    collections = json.loads(STATISTICS_FILE.read_text())["collections"]
    if collection not in collections:
        raise ValueError(f"unknown collection {collection!r}; choose one of {', '.join(collections)}")
    stats = collections[collection]
    mean, std = np.asarray(stats["yy_m"]), np.asarray(stats["yy_s"])
    first_column = [0, 2, 4]  # r11, r21, r31 of the authors' row-by-row 6-D layout
    lower, upper = first_column, [6 + i for i in first_column]  # forearm targets come first
    return DirectionStatistics(
        upper_mean=THEIR_AXES @ -mean[upper],
        upper_std=np.abs(THEIR_AXES) @ std[upper],
        lower_mean=THEIR_AXES @ -mean[lower],
        lower_std=np.abs(THEIR_AXES) @ std[lower],
    )


def bone_directions(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit upper-arm and forearm directions ``(..., 3)`` of joint angles ``(..., 5)``."""
    rotations = joint_rotations(joints)
    return rotations.upper[..., :, 0], rotations.lower[..., :, 0]


def _moment_features(upper: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """What the tilt matches: the components and their squares (one square per unit vector is
    fixed by the other two, so it is left out)."""
    return np.concatenate([upper, lower, upper[..., :2] ** 2, lower[..., :2] ** 2], axis=-1)


@dataclasses.dataclass(frozen=True)
class PosturePrior:
    """A pool of feasible postures (joint angles, twist 0) and the probability of each."""

    joints: np.ndarray
    weights: np.ndarray

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """The joint angles of one drawn posture (twist 0)."""
        return self.joints[rng.choice(len(self.joints), p=self.weights)]

    def statistics(self) -> DirectionStatistics:
        """The weighted pool's direction statistics (what :func:`fit_posture_prior` matched)."""
        upper, lower = bone_directions(self.joints)
        mean = lambda v: self.weights @ v  # noqa: E731
        std = lambda v: np.sqrt(self.weights @ (v - mean(v)) ** 2)  # noqa: E731
        return DirectionStatistics(mean(upper), std(upper), mean(lower), std(lower))


def posture_pool(rng: np.random.Generator, size: int = POOL_SIZE) -> np.ndarray:
    """Joint angles (twist 0) of postures people take: hands anywhere in reach, elbows by the rule.

    Hand positions uniform in the reachable volume from across the chest to out to the left; the
    elbow by the reaching style's posture rule (:func:`watchdemo.sim.virtual_human.natural_swivel`'s
    typical swivel) with :data:`POOL_SWIVEL_STD_DEG` of scatter; kept when the joints are within
    their limits and the hand is outside the body.
    """
    upper_len, lower_len = TYPICAL_LENGTHS_M
    reach = upper_len + lower_len
    azimuth = rng.uniform(np.radians(-80.0), np.radians(150.0), size)
    elevation = np.arcsin(rng.uniform(-1.0, 1.0, size))
    distance = reach * rng.uniform(0.45**3, 0.97**3, size) ** (1 / 3)
    unit = np.stack([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)], -1)
    wrist = distance[:, None] * unit
    swivel = typical_swivel(wrist / reach) + rng.normal(0.0, np.radians(POOL_SWIVEL_STD_DEG), size)
    elbow = swivel_ik(wrist, upper_len, lower_len, swivel)
    joints = joints_from_rotations(*arm_rotations(elbow, wrist - elbow))
    within = np.all((joints[:, :4] >= JOINT_LIMITS[:4, 0]) & (joints[:, :4] <= JOINT_LIMITS[:4, 1]), axis=-1)
    return joints[within & ~inside_body(wrist)]


def arm_rotations(upper_dir: np.ndarray, lower_dir: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment rotations (twist 0) of bone directions ``(..., 3)``: the upper arm's roll puts the forearm in its x-z plane."""
    upper_dir = upper_dir / np.linalg.norm(upper_dir, axis=-1, keepdims=True)
    lower_dir = lower_dir / np.linalg.norm(lower_dir, axis=-1, keepdims=True)
    flexion = np.arccos(np.clip((upper_dir * lower_dir).sum(-1), -1.0, 1.0))
    upper = segment_rotation(upper_dir, lower_dir)
    return upper, upper @ rot_y(-flexion)


@functools.cache
def fit_posture_prior(collection: str) -> PosturePrior:
    """Step 2: the maximum-entropy weighting of the posture pool under ``collection``'s statistics (cached).

    The pool is the same every time (its own seed), so the prior is deterministic.
    """
    joints = posture_pool(np.random.default_rng(0))
    features = _moment_features(*bone_directions(joints))
    s = recorded_directions(collection)
    target = _moment_features(s.upper_mean, s.lower_mean)
    target[6:8] += s.upper_std[:2] ** 2  # E[v^2] = mean^2 + std^2
    target[8:10] += s.lower_std[:2] ** 2

    def dual(tilt: np.ndarray) -> tuple[float, np.ndarray]:
        logits = features @ tilt
        return logsumexp(logits) - tilt @ target, softmax(logits) @ features - target

    solution = minimize(dual, np.zeros(len(target)), jac=True, method="BFGS")
    if not solution.success:
        raise RuntimeError(f"the posture prior for collection {collection} did not fit: {solution.message}")
    return PosturePrior(joints, softmax(features @ solution.x))


def add_recorded_posture_motion(builder: MotionBuilder, rng: np.random.Generator, seconds: float, collection: str) -> None:
    """Step 3: move for ``seconds`` between postures drawn like ``collection``'s, in joint space.

    Each move goes to a fresh posture of the fitted prior with a minimum-jerk profile over the joint
    angles, taking as long as a reach of the same hand distance would; the forearm twist is the
    natural one for the new hand position or, as often as in the reaching style, a deliberate turn.
    Moves whose interpolated path would take the hand through the body are drawn again. Some moves
    end in a pause.
    """
    prior, subject, elapsed = fit_posture_prior(collection), builder.subject, 0.0
    lengths = (subject.upper_arm_m, subject.lower_arm_m)
    progress = np.linspace(0.0, 1.0, 9)[:, None]
    while elapsed < seconds:
        target = prior.sample(rng).copy()
        upper_dir, lower_dir = bone_directions(target)
        wrist = upper_dir * lengths[0] + lower_dir * lengths[1]
        target[4] = deliberate_twist(rng) if rng.random() < DELIBERATE_TWIST_SHARE else natural_twist(wrist, subject, rng)
        target = np.unwrap(np.vstack([builder.joints, target]), axis=0)[1]  # the short way round
        path = joint_rotations(builder.joints + progress * (target - builder.joints))
        hand = arm_positions(path.upper, path.lower, *lengths)[1]
        if inside_body(hand).any():
            continue
        distance = np.linalg.norm(hand[-1] - hand[0])
        duration = float(np.clip((0.15 + distance / rng.uniform(0.6, 1.2)) / subject.speed, 0.25, 2.0))
        builder.move_joints(target, duration, Phase.RANDOM)
        elapsed += duration
        if rng.random() < 0.2:
            pause = rng.uniform(0.1, 0.8)
            builder.hold(pause, Phase.RANDOM)
            elapsed += pause
