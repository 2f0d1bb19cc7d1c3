"""How close the virtual watch's datagrams are to real recordings, and how far off its calibration is.

    .venv/bin/python experiments/virtual_watch_statistics.py [--subjects 12] [--seconds 60]

Pools natural random motion of many virtual subjects and prints, beside the statistics of the seed
authors' real watch-only recordings (``REAL`` below, from the statistics the authors stored with their models), the same
statistics of the simulated datagrams; and the error of the heading that calibration finds (the
largest error of the sensor model that no pose model can learn away). Writes
``experiments/results/virtual_watch_statistics.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from watchdemo.pose.calibration import calibrate
from watchdemo.record.protocol import IMU_INDEX
from watchdemo.sim.virtual_session import PHASES, make_session

ROOT = Path(__file__).resolve().parents[1]

#: The real recordings' statistics, from the protocol page.
REAL = {
    "dt_mean_s": 0.012,
    "dt_std_s": 0.009,
    "gyro_std_rad_s": [1.4, 1.8],
    "lacc_std_m_s2": [2.3, 2.8],
    "grav_std_m_s2": [3.7, 4.7],
    "grav_mean_m_s2": [-0.5, -2.3, 6.1],
    "relative_pressure_mean_hpa": -0.04,
    "relative_pressure_std_hpa": 0.07,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--subjects", type=int, default=12)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "virtual_watch_statistics.json")
    args = parser.parse_args()

    rows, headings = [], []
    for seed in range(args.subjects):
        session = make_session(task="random", seconds=args.seconds, seed=seed)
        fields = session.fields.astype(float)
        rows.append(fields[session.truth["phase"] == PHASES["random"]])
        found = calibrate(fields, session.app_version).heading_rad
        headings.append(np.degrees(np.angle(np.exp(1j * (found - session.subject.heading_rad)))))
    fields = np.concatenate(rows)
    dt = fields[:, IMU_INDEX["dt"]]
    relative = fields[:, IMU_INDEX["pressure"]] - fields[:, IMU_INDEX["cal_pressure"]]
    heading_error = np.abs(headings)
    simulated = {
        "dt_mean_s": dt.mean(),
        "dt_std_s": dt.std(),
        "gyro_std_rad_s": fields[:, 10:13].std(0).tolist(),
        "lacc_std_m_s2": fields[:, 16:19].std(0).tolist(),
        "grav_std_m_s2": fields[:, 20:23].std(0).tolist(),
        "grav_mean_m_s2": fields[:, 20:23].mean(0).tolist(),
        "relative_pressure_mean_hpa": relative.mean(),
        "relative_pressure_std_hpa": relative.std(),
    }
    result = {
        "command": f"experiments/virtual_watch_statistics.py --subjects {args.subjects} --seconds {args.seconds:g}",
        "datagrams": len(fields),
        "real": REAL,
        "simulated": simulated,
        "calibration_heading_error_deg": {"mean_abs": float(heading_error.mean()), "max_abs": float(heading_error.max())},
    }
    for key, real in REAL.items():
        value = np.round(simulated[key], 3)
        print(f"{key:28s} real {real!s:22s} virtual {value}")
    print(f"calibration heading error: mean {heading_error.mean():.1f} deg, max {heading_error.max():.1f} deg "
          f"over {args.subjects} subjects")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1, default=float) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
