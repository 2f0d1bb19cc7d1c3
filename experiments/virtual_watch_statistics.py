"""How close the virtual people's watch data and arm poses are to the seed authors' recordings.

    .venv/bin/python experiments/virtual_watch_statistics.py [--subjects 12] [--seconds 60] [--seed 5]

Held-out virtual subjects (``eval`` draw ``--seed``) make natural motion in each motion style
(``reaching``, the project's own; ``recorded``, postures drawn like the authors' people,
:mod:`watchdemo.sim.postures`). Their moving rows are read in the authors' convention, the 20
inputs as their model takes them (:func:`watchdemo.pose.wearmocap_model.their_inputs`) and the 12
targets as their data set stores them (:func:`watchdemo.pose.wearmocap.to_their_targets`), and each
number's mean and standard deviation is set beside those of both collections (the statistics
stored with the authors' models, both in ``watchdemo/sim/recorded_statistics.json``). The
``recorded`` style was fitted to 9 of these numbers (:data:`watchdemo.sim.postures.MATCHED`: the
segments' bone directions and the watch's screen normal); every other number is a check. Also the error of the heading that calibration finds.

Writes ``experiments/results/virtual_watch_statistics.json`` and ``.md`` (the table the README shows).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from watchdemo.core.rotations import quat_to_matrix
from watchdemo.pose.calibration import calibrate
from watchdemo.pose.features import session_features
from watchdemo.pose.synthetic import subject_seeds
from watchdemo.pose.wearmocap import to_their_targets
from watchdemo.pose.wearmocap_model import their_inputs
from watchdemo.sim.postures import MATCHED, STATISTICS_FILE
from watchdemo.sim.virtual_session import MOTION_STYLES, PHASES, make_session

ROOT = Path(__file__).resolve().parents[1]
#: The numbers the recorded style was fitted to; every other one is a check.
FITTED = set(MATCHED)


def style_rows(style: str, seeds: np.ndarray, seconds: float) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """The authors' inputs and targets of the moving rows of every subject, and the heading errors."""
    inputs, targets, headings = [], [], []
    for seed in seeds.tolist():
        session = make_session(task="random", seconds=seconds, seed=2 * seed, style=style)
        fields = session.fields.astype(float)
        calibration = calibrate(fields, session.app_version)
        moving = session.truth["phase"] == PHASES["random"]
        subject = session.subject
        features = session_features(session.fields, calibration, subject.upper_arm_m, subject.lower_arm_m)
        inputs.append(their_inputs(features)[moving])
        upper, lower = (quat_to_matrix(session.truth[k][moving]) for k in ("upper_arm_quat", "lower_arm_quat"))
        targets.append(to_their_targets(upper, lower))
        headings.append(float(np.degrees(np.angle(np.exp(1j * (calibration.heading_rad - subject.heading_rad))))))
    return np.concatenate(inputs), np.concatenate(targets), headings


def collections() -> dict[str, dict[str, tuple[float, float]]]:
    """Per collection, each input and target number's recorded (mean, std)."""
    out = {}
    for name, stats in json.loads(STATISTICS_FILE.read_text())["collections"].items():
        pairs = zip(stats["x_inputs"] + stats["y_targets"], stats["xx_m"] + stats["yy_m"], stats["xx_s"] + stats["yy_s"])
        out[name] = {n: (m, s) for n, m, s in pairs}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--subjects", type=int, default=12)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=5, help="which eval draw of virtual subjects (default: 5)")
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "virtual_watch_statistics.json")
    args = parser.parse_args()

    recorded = collections()
    names = list(recorded["B"])
    seeds = subject_seeds("eval", args.subjects, seed=args.seed)
    virtual, heading_errors = {}, {}
    for style in MOTION_STYLES:
        inputs, targets, headings = style_rows(style, seeds, args.seconds)
        values = np.concatenate([inputs, targets], axis=1)
        virtual[style] = {n: (float(m), float(s)) for n, m, s in zip(names, values.mean(0), values.std(0))}
        heading_errors[style] = {"mean_abs": float(np.mean(np.abs(headings))), "max_abs": float(np.max(np.abs(headings)))}

    def off(style: str, collection: str, subset) -> tuple[float, float]:
        """Over the numbers: mean |virtual mean - recorded mean| / recorded std, and mean
        |ln(virtual std / recorded std)|."""
        pairs = [(virtual[style][n], recorded[collection][n]) for n in subset if n in recorded[collection]]
        return (float(np.mean([abs(v[0] - r[0]) / r[1] for v, r in pairs])),
                float(np.mean([abs(np.log(v[1] / r[1])) for v, r in pairs])))

    groups = {
        "fitted": sorted(FITTED),
        "inputs, not fitted": [n for n in names if n.startswith("sw_") and n != "sw_dt" and n not in FITTED],
        "targets' roll, not fitted": [n for n in names if n.startswith("gt_") and n not in FITTED],
    }
    summary = {style: {c: {g: off(style, c, subset) for g, subset in groups.items()} for c in recorded} for style in MOTION_STYLES}
    columns = [f"collection {c}" for c in recorded] + [f"virtual, {s}" for s in MOTION_STYLES]
    lines = ["| number | " + " | ".join(columns) + " |", "|---|" + "---|" * len(columns)]
    for n in names:
        cells = [recorded[c].get(n) for c in recorded] + [virtual[s][n] for s in MOTION_STYLES]
        mark = " (fitted)" if n in FITTED else ""
        lines.append(f"| `{n}`{mark} | " + " | ".join("—" if c is None else f"{c[0]:.3f} ± {c[1]:.3f}" for c in cells) + " |")
    lines += ["", "Over the numbers of each group: mean |virtual mean − recorded mean| / recorded std, and mean",
              "|ln(virtual std / recorded std)| (0.10 is a spread 10% off):", "",
              "| style | collection | " + " | ".join(groups) + " |", "|---|---|" + "---|" * len(groups)]
    for style in MOTION_STYLES:
        for c in recorded:
            lines.append(f"| {style} | {c} | " + " | ".join("{:.2f}, {:.2f}".format(*summary[style][c][g]) for g in groups) + " |")
    command = f"experiments/virtual_watch_statistics.py --subjects {args.subjects} --seconds {args.seconds:g} --seed {args.seed}"
    table = "\n".join(lines)
    print(table)
    for style, error in heading_errors.items():
        print(f"{style}: calibration heading error mean {error['mean_abs']:.1f} deg, max {error['max_abs']:.1f} deg")
    result = {"command": command, "recorded": recorded, "virtual": virtual, "standardised_mean_offset": summary,
              "calibration_heading_error_deg": heading_errors}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    args.out.with_suffix(".md").write_text(f"`{command}`\n\n{table}\n")
    print(f"wrote {args.out} and {args.out.with_suffix('.md').name}")


if __name__ == "__main__":
    main()
