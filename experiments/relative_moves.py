"""How well the streaming pose follows the small moves a person makes to guide the robot.

    .venv/bin/python experiments/relative_moves.py [--seeds 3 4 5] [--moves 6]

Offline, at the app's rate: each virtual person (the intervention's tuning seeds by default) does
the current app's level hold, raises the wrist to where they stand before "follow me", then makes
one 8 cm move and a few 3 cm corrections, each followed by a 3 s still hold, with the posture the
intervention's virtual person takes (``natural_swivel``, ``natural_twist``, one scatter for all).
The datagrams go through the shipped model's streaming predictor (150 MC samples). Per hold: how
far the estimate drifts while the arm is still, and per move: how far the estimate's move is from
the wrist's true move, read at the end of the holds (what a person judges after waiting) and
0.2 s into them (what a clutch that froze the target as the arm stops would follow); and the
same moves dead-reckoned from the watch's linear acceleration (:mod:`watchdemo.live.wrist_motion`),
from the datagrams as sent and as a watch would send them whose fusion's gravity lagged the turn
of the wrist by 0.1, 0.2 or 0.4 s. Writes ``experiments/results/relative_moves.json`` (``--out``).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
from pathlib import Path

import numpy as np
import torch

from watchdemo.live.virtual_person import READY_WRIST
from watchdemo.live.wrist_motion import WristMotion
from watchdemo.pose.calibration import calibrate
from watchdemo.pose.inference import PosePredictor
from watchdemo.record.protocol import GRAV, IMU_INDEX, LACC, ROTVEC
from watchdemo.sim.sensors import apply_level_calibration, simulate_watch
from watchdemo.sim.virtual_human import (
    RELAXED,
    MotionBuilder,
    Phase,
    add_level_calibration,
    natural_swivel,
    natural_twist,
    sample_subject,
)

RESULTS = Path(__file__).with_name("results")
HOLD_S = 3.0
EARLY_S = 0.2
#: Lags of the watch fusion's gravity estimate under which the dead reckoning is measured too, s.
GRAVITY_LAGS_S = (0.1, 0.2, 0.4)


def person_session(seed: int, moves: int):
    """Datagrams, their times from the tap, the true wrist, and each hold's (start, end) seconds."""
    rng = np.random.default_rng(seed)
    subject = dataclasses.replace(sample_subject(rng), wrist="left")
    builder = MotionBuilder(subject, rng, RELAXED.copy())
    tap = add_level_calibration(builder, rng)
    builder.move_joints(RELAXED, 1.2 / subject.speed, Phase.IDLE)
    builder.hold(2.0, Phase.IDLE)
    target, holds = READY_WRIST.copy(), []
    for move in range(moves + 1):
        if move:
            target = target + rng.normal(0.0, 0.08 if move == 1 else 0.03, 3)
        distance = float(np.linalg.norm(target - builder.wrist_position()))
        posture = np.random.default_rng(seed + 50)  # one scatter for every move, as a correction keeps it
        builder.move_wrist(target[None], float(np.clip(0.5 + distance / 0.3, 0.6, 2.5)) / subject.speed,
                           Phase.TRANSITION, swivel=natural_swivel(target, subject, posture),
                           twist=natural_twist(target, subject, np.random.default_rng(seed + 50)))
        start = builder.seconds
        builder.hold(HOLD_S, Phase.IDLE)
        holds.append((start, builder.seconds))
    motion = builder.build()
    stream = simulate_watch(motion, subject, rng, datetime.datetime.now())
    first = apply_level_calibration(stream.fields, stream.send_time_s, tap)
    truth = motion.positions(subject)[1][stream.sample_index[first:]]
    return subject, stream.fields[first:], stream.send_time_s[first:] - tap, truth, [(a - tap, b - tap) for a, b in holds]


def lagging_gravity(fields: np.ndarray, lag_s: float) -> np.ndarray:
    """The datagrams as a watch whose fusion's gravity lags by ``lag_s`` would send them: the
    linear acceleration keeps the difference between the gravity now and the lagging one."""
    fields = fields.copy()
    gravity = fields[:, GRAV]
    lagging = np.empty_like(gravity)
    lagging[0] = gravity[0]
    for i in range(1, len(fields)):
        share = 1.0 - np.exp(-fields[i, IMU_INDEX["dt"]] / lag_s)
        lagging[i] = lagging[i - 1] + share * (gravity[i] - lagging[i - 1])
    fields[:, LACC] += gravity - lagging
    return fields


def wrist_motion(fields: np.ndarray) -> np.ndarray:
    """:class:`WristMotion`'s displacement after each datagram, under the stream's own calibration."""
    calibration = calibrate(fields)
    motion = WristMotion()
    return np.array([motion.push(row, calibration.orientation(row[ROTVEC])).copy() for row in fields])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[3, 4, 5])
    parser.add_argument("--moves", type=int, default=6)
    parser.add_argument("--out", type=Path, default=RESULTS / "relative_moves.json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    predictor = PosePredictor.load()
    holds, moves = [], []
    for seed in args.seeds:
        subject, fields, times, truth, spans = person_session(seed, args.moves)
        stream = predictor.stream(subject.upper_arm_m, subject.lower_arm_m)
        estimate = np.array([stream.push(row).wrist_mean[0] for row in fields])
        dead_reckoned = {"as_sent": wrist_motion(fields)}
        dead_reckoned.update({f"gravity_lag_{lag:g}s": wrist_motion(lagging_gravity(fields, lag)) for lag in GRAVITY_LAGS_S})
        previous = None
        for start, end in spans:
            early, late = np.searchsorted(times, start + EARLY_S), min(np.searchsorted(times, end), len(times)) - 1
            holds.append({"seed": seed, "drift_cm": 100 * float(np.linalg.norm(estimate[late] - estimate[early])),
                          "error_cm_early": 100 * float(np.linalg.norm(estimate[early] - truth[early])),
                          "error_cm_late": 100 * float(np.linalg.norm(estimate[late] - truth[late])),
                          "wrist_motion_drift_cm": 100 * float(np.linalg.norm(
                              dead_reckoned["as_sent"][late] - dead_reckoned["as_sent"][early]))})
            if previous is not None:
                true_move = truth[late] - truth[previous[1]]
                moves.append({
                    "seed": seed, "true_move_cm": 100 * float(np.linalg.norm(true_move)),
                    "move_error_cm_at_hold_ends": 100 * float(np.linalg.norm(estimate[late] - estimate[previous[1]] - true_move)),
                    "move_error_cm_early_in_holds": 100 * float(np.linalg.norm(
                        estimate[early] - estimate[previous[0]] - (truth[early] - truth[previous[0]]))),
                    **{f"wrist_motion_{name}_error_cm": 100 * float(np.linalg.norm(path[late] - path[previous[1]] - true_move))
                       for name, path in dead_reckoned.items()},
                })
            previous = (early, late)
    summary = {
        "hold_drift_cm_mean": float(np.mean([h["drift_cm"] for h in holds])),
        "hold_drift_cm_max": float(np.max([h["drift_cm"] for h in holds])),
        "wrist_motion_hold_drift_cm_max": float(np.max([h["wrist_motion_drift_cm"] for h in holds])),
        "true_move_cm_mean": float(np.mean([m["true_move_cm"] for m in moves])),
        "move_error_cm_at_hold_ends_mean": float(np.mean([m["move_error_cm_at_hold_ends"] for m in moves])),
        "move_error_cm_early_in_holds_mean": float(np.mean([m["move_error_cm_early_in_holds"] for m in moves])),
        **{key + "_mean": float(np.mean([m[key] for m in moves])) for key in moves[0] if key.startswith("wrist_motion")},
        **{key + "_max": float(np.max([m[key] for m in moves])) for key in moves[0] if key.startswith("wrist_motion")},
    }
    for key, value in summary.items():
        print(f"{key}: {value:.1f}")
    command = ("experiments/relative_moves.py --seeds " + " ".join(map(str, args.seeds)) + f" --moves {args.moves}"
               + ("" if args.out == RESULTS / "relative_moves.json" else f" --out {args.out.name}"))
    args.out.write_text(json.dumps({"command": command, "summary": summary, "holds": holds, "moves": moves}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
