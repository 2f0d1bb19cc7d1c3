"""Peak memory of a pose training stage: making its subjects, then a short warm start on them.

    .venv/bin/python experiments/bench_training_memory.py [--subjects 300] [--out PATH]

A training stage (``experiments/train_default_pose.py --init ...``) holds every subject's rows in
memory, so its peak grows with the subjects: the seventh stage, 2,800 subjects (29.7M rows),
peaked at 20.8 GB on this 24 GB machine, and the eighth, 3,200 subjects (33.9M rows), at 14.3 GB,
with the second change below and before the first. This measures the same path, the shipped model
as the warm start and one short epoch, and reports the peak resident memory after making the
subjects and after training, and per row of training data. On 300 subjects (3.2M rows): 1.01 GB
after making them, 1.31 GB after training; on the eighth stage's 3,200, 7.22 GB and 8.57 GB
(``--out experiments/results/bench_training_memory_3200.json``). Three changes brought it there,
each measured on the same 300 subjects:

- making the subjects copies each recording, as it is made, into the dataset's columns, which grow
  a block at a time (:meth:`watchdemo.pose.dataset.PoseDataset.concatenate` of a generator): 1.48
  and 1.88 GB before, when every recording and their concatenation were held at once;
- training encodes its targets in chunks (``watchdemo.pose.training.TARGET_CHUNK_ROWS``): 2.50 GB
  after training before;
- it writes the chunks, a quarter of a million rows each, into one array: 1.41 GB after training
  when it joined chunks of a million rows (in the same session; 1.44 GB writing chunks that size
  into one array, whose encoding then sets the peak). On 3,200 subjects joining them peaked at
  9.88 GB (``bench_training_memory_3200_joined_targets.json``).

The interpreter, torch and the model take 0.27 GB before any subject; the rest grows with the rows.
Writes ``experiments/results/bench_training_memory.json`` unless ``--out`` names another file.
"""

from __future__ import annotations

import argparse
import json
import resource
from pathlib import Path

import torch

from watchdemo.pose.models import PoseModel
from watchdemo.pose.synthetic import SyntheticSpec, subject_seeds, synthetic_dataset
from watchdemo.pose.training import TrainingConfig, train_pose_model

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "experiments" / "results" / "bench_training_memory.json"


def peak_gb() -> float:
    """Peak resident memory of this process so far, GB (Linux reports kilobytes)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--subjects", type=int, default=300, help="training subjects to make")
    parser.add_argument("--out", type=Path, default=RESULTS, help="where to write the figures")
    args = parser.parse_args()
    torch.set_num_threads(1)
    init, metadata = PoseModel.load(ROOT / "watchdemo" / "pose" / "default_model.pt")
    spec = SyntheticSpec(shelf_goals=6, styles=tuple(metadata["train_styles"]))  # the shipped model's subjects
    train = synthetic_dataset(subject_seeds("train", args.subjects), spec)
    val = synthetic_dataset(subject_seeds("val", 20), spec, progress=False)
    made = peak_gb()
    training = TrainingConfig(max_epochs=1, rows_per_epoch=20_000, batch_size=512)
    train_pose_model(init.config, train, val, training, progress=False, init=init)
    trained = peak_gb()
    rows = len(train)
    report = {
        "command": f"experiments/bench_training_memory.py --subjects {args.subjects}"
        + ("" if args.out == RESULTS else f" --out {args.out}"),
        "subjects": args.subjects,
        "rows": rows,
        "peak_after_making_gb": round(made, 3),
        "peak_after_training_gb": round(trained, 3),
        "added_by_training_bytes_per_row": round((trained - made) * 1e9 / rows, 1),
        "peak_bytes_per_row": round(trained * 1e9 / rows, 1),
    }
    args.out.write_text(json.dumps(report, indent=1) + "\n")
    print(f"{rows} rows: peak {made:.2f} GB after making the subjects, {trained:.2f} GB after training "
          f"({report['peak_bytes_per_row']:.0f} bytes per row); wrote {args.out}")


if __name__ == "__main__":
    main()
