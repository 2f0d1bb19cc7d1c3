"""How far off the calibration and the pose are under each app release's calibration convention.

    .venv/bin/python experiments/calibration_conventions.py [--subjects 12] [--seconds 60] [--seed 7]

Held-out virtual subjects (the ``eval`` seed range, draw ``--seed``; neither the model nor any
threshold was tuned on them) record natural motion and shelf demos with the current app (a level
hold across the body before streaming) and with the older releases (chest height, then arm
forward). For each, against the virtual person's truth:

- heading: the facing direction the calibration finds, degrees off the true one;
- pressure reference: the height the relative pressure reads as zero, centimetres off the height
  of the current app's reference (the watch in the level hold; for the older releases, the chest
  hold moved down by ``CHEST_ABOVE_LEVEL_HOLD_M``), fitted over each recording;
- convention and wrist: how often they are read off a recording whose metadata does not say;
- pose: the shipped model's combined error, calibrated by the right convention and by the wrong one.

Writes ``experiments/results/calibration_conventions.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from watchdemo.pose.calibration import calibrate
from watchdemo.pose.dataset import PoseDataset
from watchdemo.pose.evaluation import dataset_errors, error_summary
from watchdemo.pose.inference import PosePredictor
from watchdemo.pose.synthetic import (
    SyntheticSpec,
    session_dataset,
    subject_seeds,
    subject_sessions,
)
from watchdemo.record.protocol import CONVENTIONS, HPA_PER_METRE, IMU_INDEX
from watchdemo.sim.virtual_session import PHASES

ROOT = Path(__file__).resolve().parents[1]
SCORED = [PHASES[name] for name in ("random", "demo", "place", "return")]


def watch_height(session) -> np.ndarray:
    """True height of the watch (not the wrist) at each datagram, body frame."""
    forearm = session.truth["wrist"] - session.truth["elbow"]
    forearm /= np.linalg.norm(forearm, axis=1, keepdims=True)
    return (session.truth["wrist"] - session.subject.watch_offset_m * forearm)[:, 2]


def reference_height_error_cm(session, calibration, level_hold_height: float) -> float:
    """Height at which relative pressure reads zero, minus the level hold's, fitted over the motion."""
    relative = calibration.relative_pressure(session.fields[:, IMU_INDEX["pressure"]])
    moving = np.isin(session.truth["phase"], SCORED)
    implied_zero = watch_height(session)[moving] + relative[moving] / HPA_PER_METRE
    return float(100 * (np.median(implied_zero) - level_hold_height))


def level_hold_height(subject_seed: int, spec: SyntheticSpec) -> float:
    """The watch's true height in a current-app level hold of this subject (for older recordings)."""
    session = subject_sessions(subject_seed, SyntheticSpec(spec.random_seconds, 0, "current"))[0]
    hold = session.truth["phase"] == PHASES["calib_level"]
    return float(watch_height(session)[hold].mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--subjects", type=int, default=12)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=7, help="eval draw of subjects (the model trains on none)")
    parser.add_argument("--mc-samples", type=int, default=10)
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "calibration_conventions.json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    predictor = PosePredictor.load()
    seeds = subject_seeds("eval", args.subjects, seed=args.seed).tolist()
    started = time.monotonic()
    result: dict = {
        "command": f"experiments/calibration_conventions.py --subjects {args.subjects} --seconds {args.seconds:g} --seed {args.seed}",
        "subjects": seeds,
        "conventions": {},
    }
    for convention in CONVENTIONS:
        spec = SyntheticSpec(random_seconds=args.seconds, shelf_goals=6, app_version=convention)
        headings, references, inferred, wrists, notes = [], [], 0, 0, 0
        right, wrong = [], []
        for seed in seeds:
            subject_hold = level_hold_height(seed, spec)
            for session in subject_sessions(seed, spec):
                own_hold = session.truth["phase"] == PHASES["calib_level"]
                hold_height = float(watch_height(session)[own_hold].mean()) if own_hold.any() else subject_hold
                stated = calibrate(session.fields, convention)
                unstated = calibrate(session.fields, None)
                turn = np.angle(np.exp(1j * (stated.heading_rad - session.subject.heading_rad)))
                headings.append(abs(np.degrees(turn)))
                references.append(reference_height_error_cm(session, stated, hold_height))
                inferred += unstated.convention == convention
                wrists += unstated.wrist == "left"
                notes += bool(stated.notes)
                other = next(c for c in CONVENTIONS if c != convention)
                right.append(session_dataset(session, seed))
                wrong.append(session_dataset(session, seed, read_as=other))
        count = len(headings)
        pose = {}
        for name, parts in (("right_convention", right), ("wrong_convention", wrong)):
            wrist_error, elbow_error = dataset_errors(predictor, PoseDataset.concatenate(parts), args.mc_samples)
            pose[name] = error_summary(wrist_error, elbow_error)
        result["conventions"][convention] = {
            "recordings": count,
            "heading_error_deg": {"mean": float(np.mean(headings)), "max": float(np.max(headings))},
            "reference_height_error_cm": {
                "mean": float(np.mean(references)),
                "mean_abs": float(np.mean(np.abs(references))),
                "max_abs": float(np.max(np.abs(references))),
            },
            "convention_inferred_share": inferred / count,
            "wrist_found_share": wrists / count,
            "recordings_with_notes": notes,
            "pose": pose,
        }
        entry = result["conventions"][convention]
        print(
            f"{convention:8s} heading {entry['heading_error_deg']['mean']:.1f} deg (max {entry['heading_error_deg']['max']:.1f}); "
            f"reference height {entry['reference_height_error_cm']['mean']:+.1f} cm "
            f"(mean abs {entry['reference_height_error_cm']['mean_abs']:.1f}, max {entry['reference_height_error_cm']['max_abs']:.1f}); "
            f"convention read off {100 * entry['convention_inferred_share']:.0f}%, wrist {100 * entry['wrist_found_share']:.0f}% "
            f"of {count}; pose {pose['right_convention']['combined_mean_cm']:.1f} cm, read as the other "
            f"{pose['wrong_convention']['combined_mean_cm']:.1f} cm"
        )
    result["seconds"] = round(time.monotonic() - started, 1)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out} ({result['seconds']:.0f} s)")


if __name__ == "__main__":
    main()
