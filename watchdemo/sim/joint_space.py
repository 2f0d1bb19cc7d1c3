"""A fourth motion style: postures drawn uniformly over the joints' range, with no posture rule.

The other styles each carry a belief about how arms are held: the reaching and rhythmic styles
place the elbow by a posture rule (:func:`watchdemo.sim.virtual_human.natural_swivel`), and the
recorded style reweighs postures to the seed authors' statistics. A model trained on them learns
those beliefs, and leaving one style out of training shows what that costs on people who hold their
arms otherwise (``experiments/results/motion_styles_loso.md``). This style (``"uniform"``) holds no
such belief: each of the five joints (azimuth, elevation, humeral rotation, elbow flexion, forearm
twist) is drawn uniformly within its limits (:data:`watchdemo.core.kinematics.JOINT_LIMITS`),
independently of the others, and the arm moves there along a minimum-jerk profile in joint space,
as long as a reach of the same hand distance would take. Postures and paths that would put the
hand in the body are drawn again; one move in five ends in a pause.

It is the project's own choice, fitted to nothing.
"""

from __future__ import annotations

import numpy as np

from watchdemo.core.kinematics import JOINT_LIMITS, arm_positions, joint_rotations
from watchdemo.sim.virtual_human import MotionBuilder, Phase, inside_body, maybe_pause, reach_seconds

#: Points along a move's joint-space path checked against the body. With 9, an overhead move could
#: pass through the head between two of them (9 of 12 60 s sessions, seeds 0-11, did); with 33, two
#: of those sessions still graze the top of the head for one datagram, by the joints' postural sway.
_PATH_CHECKS = 33


def uniform_posture(rng: np.random.Generator) -> np.ndarray:
    """Joint angles ``(5,)`` drawn uniformly within :data:`JOINT_LIMITS`, each on its own."""
    return rng.uniform(JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1])


def add_uniform_posture_motion(builder: MotionBuilder, rng: np.random.Generator, seconds: float) -> None:
    """Move for ``seconds`` between postures drawn by :func:`uniform_posture` (module docstring)."""
    subject, elapsed = builder.subject, 0.0
    lengths = (subject.upper_arm_m, subject.lower_arm_m)
    progress = np.linspace(0.0, 1.0, _PATH_CHECKS)[:, None]
    while elapsed < seconds:
        target = uniform_posture(rng)
        path = joint_rotations(builder.joints + progress * (target - builder.joints))
        hand = arm_positions(path.upper, path.lower, *lengths)[1]
        if inside_body(hand[1:]).any():  # not the start: an arm that begins in the body may leave it
            continue
        duration = reach_seconds(np.linalg.norm(hand[-1] - hand[0]), subject, rng)
        builder.move_joints(target, duration, Phase.RANDOM)
        elapsed += duration + maybe_pause(builder, rng)
