"""A third motion style: rhythmic everyday motion (waving, wiping, stirring, hammering).

The reaching style (:func:`watchdemo.sim.virtual_human.add_random_motion`) and the recorded-postures
style (:mod:`watchdemo.sim.postures`) both go from posture to posture, one minimum-jerk move at a
time. Much of what hands do all day is rhythmic instead: a few joints swing back and forth about a
working posture, a second or more at a time, at one to three cycles a second. This style
(``"rhythmic"``) alternates a reach to a place in the everyday working space (as the reaching style
makes it) with a bout of one such rhythm there (:data:`RHYTHMS`), so its watch sees sustained
periodic turning and acceleration that neither other style has.

The rhythms' joints, amplitudes and frequencies are this project's own choices, kept inside what the
named activities look like; they are not fitted to any recording.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from watchdemo.core.kinematics import JOINT_LIMITS, arm_positions, joint_rotations
from watchdemo.sim.virtual_human import (
    MotionBuilder,
    Phase,
    inside_body,
    natural_swivel,
    natural_twist,
    random_wrist_target,
    reach_seconds,
)


@dataclasses.dataclass(frozen=True)
class Rhythm:
    """A kind of rhythmic motion: per joint (azimuth, elevation, humeral, flexion, twist) the range
    of its swing's amplitude and its lag behind the first joint, in degrees, and the range of the
    frequency in Hz."""

    amplitude_deg: tuple[tuple[float, float], ...]
    lag_deg: tuple[float, ...]
    frequency_hz: tuple[float, float]


#: The rhythms a person falls into.
RHYTHMS = {
    "wave": Rhythm(((0, 0), (0, 5), (0, 0), (5, 15), (20, 45)), (0, 0, 0, 0, 0), (1.0, 2.5)),
    "wipe": Rhythm(((10, 25), (0, 5), (0, 10), (5, 20), (0, 10)), (0, 0, 0, 90, 0), (0.7, 1.5)),
    "stir": Rhythm(((5, 12), (5, 12), (0, 0), (0, 8), (0, 0)), (0, 90, 0, 180, 0), (0.8, 1.5)),
    "hammer": Rhythm(((0, 5), (5, 15), (0, 0), (10, 25), (0, 0)), (0, 0, 0, 0, 0), (1.2, 3.0)),
}
#: How long one bout lasts, seconds.
BOUT_S = (1.5, 5.0)


def _fits(joints: np.ndarray, amplitude: np.ndarray, subject_lengths: tuple[float, float]) -> bool:
    """Whether swinging by ``amplitude`` about ``joints`` stays within the joint limits and keeps the
    hand out of the body (checked at the extremes of every joint's swing together)."""
    corners = joints + np.array([[1.0], [-1.0]]) * amplitude
    if np.any(corners < JOINT_LIMITS[:, 0]) or np.any(corners > JOINT_LIMITS[:, 1]):
        return False
    rotations = joint_rotations(corners)
    return not inside_body(arm_positions(rotations.upper, rotations.lower, *subject_lengths)[1]).any()


def add_rhythmic_motion(builder: MotionBuilder, rng: np.random.Generator, seconds: float) -> None:
    """Reach to a working place, fall into a rhythm there for a bout, and again, for ``seconds``.

    A bout whose swing would leave the joints' range or pass through the body is given a smaller
    amplitude, halved until it fits.
    """
    subject, elapsed = builder.subject, 0.0
    lengths = (subject.upper_arm_m, subject.lower_arm_m)
    names = sorted(RHYTHMS)
    while elapsed < seconds:
        here, target = builder.wrist_position(), random_wrist_target(subject, rng, functional=True)
        duration = reach_seconds(np.linalg.norm(target - here), subject, rng)
        builder.move_wrist(target[None], duration, Phase.RANDOM, swivel=natural_swivel(target, subject, rng),
                           twist=natural_twist(target, subject, rng))
        rhythm = RHYTHMS[names[rng.integers(len(names))]]
        low, high = np.radians(np.array(rhythm.amplitude_deg)).T
        amplitude = rng.uniform(low, high) * rng.choice([-1.0, 1.0], 5)
        for _ in range(4):
            if _fits(builder.joints, amplitude, lengths):
                break
            amplitude = amplitude / 2
        else:
            amplitude = np.zeros(5)
        bout = rng.uniform(*BOUT_S)
        builder.oscillate(amplitude, rng.uniform(*rhythm.frequency_hz), bout, Phase.RANDOM,
                          lag_rad=np.radians(rhythm.lag_deg))
        elapsed += duration + bout
