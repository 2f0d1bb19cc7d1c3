"""A second motion style: arm postures drawn like those of the people the seed authors recorded.

The project's own natural motion (:func:`watchdemo.sim.virtual_human.add_random_motion`, style
``"reaching"``) sends the hand to places and lets the elbow and forearm follow by posture rules; its
upper arm hangs about 55 degrees below horizontal on average. The people in the authors'
motion-capture recordings held their arms far higher. The one public description of how they were
posed is the statistics stored with the authors' models (``recorded_statistics.json``, both
collections, unchanged): the mean and standard deviation of every input and target number.
Two groups of those numbers fix a posture without any convention of the authors' motion capture:

- a segment's bone direction is the first column of its calibrated rotation, negated (their
  left-arm bone axis is ``-X``): targets 1, 3, 5 of each segment;
- the forearm's roll shows in the watch's calibrated orientation, which is the device's own frame:
  inputs ``sw_6drr_cal_2, 4, 6`` are the screen's normal. (``sw_6drr_cal_1, 3, 5``, the device's
  x axis, run along the forearm, so they say again what the forearm's bone direction says; the
  two differ a little in the recordings, by how watches and markers sat, and asking for both
  exactly has no solution.) The targets' second columns carry the roll in their motion-capture
  segment frames, a convention of theirs, and are not used.

This style (``"recorded"``) draws postures matched to those 9 numbers, in three steps:

1. Read the recorded statistics (:func:`recorded_numbers`).
2. Weigh a large pool of postures (:func:`posture_pool`: hands anywhere in reach, the elbow by the
   reaching style's posture rule with a wider scatter, any forearm twist) so that the weighted
   numbers have exactly the recorded means and standard deviations and are otherwise as spread as
   the pool allows: the maximum-entropy distribution under those moments
   (:func:`fit_posture_prior`, exponential tilting; its dual is a smooth convex problem of 15
   numbers that BFGS solves in about a second).
3. Move between drawn postures in joint space with minimum-jerk profiles
   (:func:`add_recorded_posture_motion`): interpolated joint angles, not hand paths, so the style
   differs from the reaching one in how it moves as well as where.

Only the marginal statistics are public, not how the segments go together. The pool keeps the
coupling people show (for a hand position, the elbow's height is nearly fixed: see
:func:`watchdemo.sim.virtual_human.natural_swivel`). Measured while developing: normal draws per
segment, normalised and rejected when infeasible, could not be moment-matched (the kept share fell
under 1% and the fit oscillated); a pool of independent joint angles could, but its segments are
then unrelated and no model, the authors' included (20 cm), can tell the upper arm from the watch.

Measured on held-out subjects (``experiments/wearmocap_model.py``, ``experiments/motion_styles.py``):
the authors' real-data model places this style's arms within 15.5 cm (a constant guess: 25.4), where
it scores 24.6 cm on the reaching style; the 8 roll numbers it was not fitted to come within
0.16-0.22 of the recorded spread of the recordings' means (reaching: 0.46-0.65).
"""

from __future__ import annotations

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
from watchdemo.core.wearmocap_frame import M, S, to_their_sixd
from watchdemo.sim.virtual_human import (
    NOMINAL_MOUNT,
    MotionBuilder,
    Phase,
    inside_body,
    maybe_pause,
    reach_seconds,
    typical_swivel,
)

#: The authors' input and target statistics of both collections, as stored with their models.
STATISTICS_FILE = Path(__file__).with_name("recorded_statistics.json")
#: The authors' collections in that file: B (68 recordings, with their 2023-12 model), A (28, 2024-06).
COLLECTIONS = ("A", "B")
#: The numbers the style matches, in the order of :func:`posture_numbers`.
MATCHED = (
    *(f"gt_uarm_6drr_cal_{i}" for i in (1, 3, 5)),
    *(f"gt_larm_6drr_cal_{i}" for i in (1, 3, 5)),
    *(f"sw_6drr_cal_{i}" for i in (2, 4, 6)),
)
#: Which of them also have their second moment matched: all but one component of each unit vector
#: (the squares of a unit vector's components sum to 1, so the last one follows).
SQUARED = (0, 1, 3, 4, 6, 7)
#: Arm lengths of the posture pool (a typical adult; each subject moves with their own).
TYPICAL_LENGTHS_M = (0.30, 0.25)
#: Postures in the pool before those an arm cannot take are dropped.
POOL_SIZE = 200_000
#: Scatter of the pool's elbows about the posture rule's. The rule's own (the reaching style's
#: 5-degree per-move scatter and 6-degree habit) cannot give the recorded statistics: tilted to
#: them, the pool's weight sits on 46-95 postures; with 20 degrees, on thousands (effective sample
#: size, measured while developing). The recordings' people swing their elbows more than the rule.
POOL_SWIVEL_STD_DEG = 20.0
#: How much longer than a reach of the same distance each collection's people take over a move:
#: collection B moved far more calmly than A (its watches' gyro spread 0.8-1.3 rad/s against
#: 1.4-1.8, linear acceleration 1.1-1.2 m/s^2 against 2.3-2.8). Chosen among 1.0-1.6 for the
#: least squared log-ratio of those six spreads to the recorded ones, on subjects of seeds of their
#: own (1000-1005, not a pose split): A 1.0, B 1.5 (B at 1.5: gyro 0.92/0.88/1.24 rad/s, linear
#: acceleration 1.17/1.32/1.21 m/s^2).
MOVE_TIME_SCALE = {"A": 1.0, "B": 1.5}


def recorded_numbers(collection: str) -> tuple[np.ndarray, np.ndarray]:
    """Step 1: the recorded mean and standard deviation of each :data:`MATCHED` number."""
    collections = json.loads(STATISTICS_FILE.read_text())["collections"]
    if collection not in collections:
        raise ValueError(f"unknown collection {collection!r}; choose one of {', '.join(collections)}")
    stats = collections[collection]
    names = stats["x_inputs"] + stats["y_targets"]
    mean, std = (dict(zip(names, stats[a] + stats[b])) for a, b in (("xx_m", "yy_m"), ("xx_s", "yy_s")))
    return np.array([mean[n] for n in MATCHED]), np.array([std[n] for n in MATCHED])


def posture_numbers(joints: np.ndarray) -> np.ndarray:
    """The :data:`MATCHED` numbers of postures ``(..., 5)``, in the authors' frame and layout.

    The bone directions as their targets hold them (``-X`` along the bone, so the first column is
    minus the direction); the screen normal of a nominally worn watch as their inputs hold it.
    """
    rotations = joint_rotations(joints)
    bone_columns = [-(M.T @ r[..., :, 0:1])[..., 0] for r in (rotations.upper, rotations.lower)]
    watch = to_their_sixd(M.T @ rotations.lower @ NOMINAL_MOUNT @ S)[..., 1::2]
    return np.concatenate([*bone_columns, watch], axis=-1)


def _moment_features(numbers: np.ndarray) -> np.ndarray:
    return np.concatenate([numbers, numbers[..., SQUARED] ** 2], axis=-1)


def arm_rotations(upper_dir: np.ndarray, lower_dir: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment rotations (twist 0) of bone directions ``(..., 3)``: the upper arm's roll puts the
    forearm in its x-z plane, as the joint angles do."""
    upper_dir = upper_dir / np.linalg.norm(upper_dir, axis=-1, keepdims=True)
    lower_dir = lower_dir / np.linalg.norm(lower_dir, axis=-1, keepdims=True)
    flexion = np.arccos(np.clip((upper_dir * lower_dir).sum(-1), -1.0, 1.0))
    upper = segment_rotation(upper_dir, lower_dir)
    return upper, upper @ rot_y(-flexion)


def posture_pool(rng: np.random.Generator, size: int = POOL_SIZE) -> np.ndarray:
    """Joint angles of postures an arm can take: hands anywhere in reach, elbows by the rule.

    Hand positions uniform in the reachable volume from across the chest to out to the left; the
    elbow by the reaching style's posture rule (:func:`watchdemo.sim.virtual_human.typical_swivel`)
    with :data:`POOL_SWIVEL_STD_DEG` of scatter; any forearm twist within the joint's range; kept
    when the joints are within their limits and the hand is outside the body.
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
    joints[:, 4] = rng.uniform(*JOINT_LIMITS[4], size)
    within = np.all((joints >= JOINT_LIMITS[:, 0]) & (joints <= JOINT_LIMITS[:, 1]), axis=-1)
    return joints[within & ~inside_body(wrist)]


class PosturePrior:
    """A pool of postures (joint angles) and the probability of each."""

    def __init__(self, joints: np.ndarray, weights: np.ndarray):
        self.joints, self.weights = joints, weights

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """The joint angles of one drawn posture."""
        return self.joints[rng.choice(len(self.joints), p=self.weights)].copy()

    def statistics(self) -> tuple[np.ndarray, np.ndarray]:
        """The weighted pool's mean and standard deviation of each :data:`MATCHED` number."""
        numbers = posture_numbers(self.joints)
        mean = self.weights @ numbers
        return mean, np.sqrt(self.weights @ (numbers - mean) ** 2)

    def effective_size(self) -> float:
        """How many equally weighted postures the weights are worth (Kish's effective sample size)."""
        return float(1.0 / np.sum(self.weights**2))


@functools.cache
def fit_posture_prior(collection: str) -> PosturePrior:
    """Step 2: the maximum-entropy weighting of the posture pool under ``collection``'s statistics (cached).

    The pool is the same every time (its own seed), so the prior is deterministic.
    """
    joints = posture_pool(np.random.default_rng(0))
    features = _moment_features(posture_numbers(joints))
    mean, std = recorded_numbers(collection)
    target = _moment_features(mean)
    target[len(mean):] += std[list(SQUARED)] ** 2  # E[v^2] = mean^2 + std^2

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
    angles, taking as long as a reach of the same hand distance would, times the collection's
    :data:`MOVE_TIME_SCALE`. Moves whose interpolated path
    would take the hand through the body are drawn again. Some moves end in a pause.
    """
    prior, subject, elapsed = fit_posture_prior(collection), builder.subject, 0.0
    lengths = (subject.upper_arm_m, subject.lower_arm_m)
    progress = np.linspace(0.0, 1.0, 9)[:, None]
    while elapsed < seconds:
        target = np.unwrap(np.vstack([builder.joints, prior.sample(rng)]), axis=0)[1]  # the short way round
        path = joint_rotations(builder.joints + progress * (target - builder.joints))
        hand = arm_positions(path.upper, path.lower, *lengths)[1]
        if inside_body(hand).any():
            continue
        duration = reach_seconds(np.linalg.norm(hand[-1] - hand[0]), subject, rng) * MOVE_TIME_SCALE[collection]
        builder.move_joints(target, duration, Phase.RANDOM)
        elapsed += duration + maybe_pause(builder, rng)
