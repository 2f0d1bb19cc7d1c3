"""Train the pose model shipped in the package (``watchdemo/pose/default_model.pt``).

    .venv/bin/python experiments/train_default_pose.py [--out PATH] [--subjects N] [--styles STYLE...] [--minutes M]
        [--lstm-hidden W] [--lstm-layers L] [--no-elbow-acceleration] [--init MODEL.pt --learning-rate LR]
        [--cache DIR]

Virtual subjects from the ``train`` seed range (see :mod:`watchdemo.pose.synthetic`), early stopping
on ``val`` subjects, evaluation on fresh ``eval`` subjects (seed 0) doing natural motion (in the
reaching style and, apart, in the recorded-postures style) and reach-and-place demos to shelf goals;
``--styles`` picks the training subjects' motion styles (a mixture splits them evenly); writes
``experiments/results/default_pose.json`` with the settings, the training history and the figures.
Then ``experiments/calibrate_spread.py --styles ... --write`` fits the model's spread on validation
subjects of the same styles.

The shipped model is trained in eight stages. The defaults are the first: a 192-unit, two-layer
LSTM given the elbow's acceleration that the watch implies as well as the watch's readings
(:func:`watchdemo.pose.features.elbow_acceleration`, three inputs more), 400 subjects, a third in
each motion style, 360 epochs with the learning rate annealed along a cosine to 5% (2 h 16 min
here at one thread; ``experiments/results/elbow_first_stage.json``). Each later stage goes on from
the one before on 400 more subjects (800, 1,200, ... 3,200), at a lower rate::

    experiments/train_default_pose.py --init PREVIOUS_STAGE.pt --subjects N --epochs 100 \
        --learning-rate 3e-4 --final-lr-fraction 0.1 --threads 2 --cache DIR

(23-28 min each at two threads; with ``--cache`` each makes only its 400 new subjects, 2-3 min).
On held-out subjects (eval draw 0) the combined error on reaching, recorded and demos goes from
5.0, 6.0 and 3.0 cm (first stage, validation loss 0.173) to 4.2, 5.0 and 2.4 (eighth, 0.153).
Every stage's training record is ``experiments/results/elbow_*_stage.json`` (the shipped one's
``default_pose.json``), and ``experiments/results/loso_elbow_acceleration.md`` compares each with
the same stage without the inputs (``--no-elbow-acceleration``): the line of stages shipped
before, whose records are ``experiments/results/default_pose_*_stage.json`` and whose figures
downstream ``experiments/results/pose_stages.md`` keeps. At every stage the inputs take
0.007-0.009 off the validation loss, as much as three to four stages of 400 more subjects; without
them the eighth stage reaches 0.161 and 4.5, 5.4 and 2.5 cm. Training at 2,800 subjects peaked at
20.8 GB of this 24 GB machine before training encoded its targets in chunks
(:data:`watchdemo.pose.training.TARGET_CHUNK_ROWS`) and making the subjects stopped holding them
twice: ``experiments/bench_training_memory.py --subjects 3200`` (the same subjects, one short
epoch) now peaks at 8.57 GB.

The validation subjects chose each step (these comparisons are of the line without the inputs):
the same 100 epochs on the first stage's own 400 subjects gave 5.4, 6.3 and 3.1, validation loss
0.182 (``experiments/results/candidate_pose_warm400.json``), and the third stage at a third of the
rate 5.2, 6.0 and 2.8, 0.174 (``experiments/results/candidate_pose_warm1200_lr1e-4.json``).
The first stage is 5-7% closer than the same recipe at 128 units (6.0, 6.8, 5.6 and 3.4; validation
loss 0.194); a third layer of 128 units learned no faster than two (0.220 against 0.222 after 120
epochs). With 240 epochs at a constant rate the 128-unit model's validation loss was still falling
(0.204 at the end, against 0.193), and it was 0.3-0.6 cm worse everywhere. The model shipped
before those, trained on ``reaching`` alone (200 subjects), was as good on reaching and 11 cm worse
on the recorded postures (``experiments/results/motion_styles_loso.md``). Given the elbow's
acceleration as a warm start (zero weights from the new inputs, 30 epochs on 400 of its subjects),
the line without them gained nothing, so the line was trained again from its first stage. With
``--init`` of a model without them, training goes on from that model with zero weights from them
(:func:`watchdemo.pose.training.with_elbow_acceleration`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path

import torch

from watchdemo.pose.evaluation import evaluate
from watchdemo.pose.inference import PosePredictor
from watchdemo.pose.models import PoseModel, PoseModelConfig
from watchdemo.pose.synthetic import SyntheticSpec, subject_seeds, synthetic_dataset
from watchdemo.pose.training import TrainingConfig, train_pose_model, with_elbow_acceleration

ROOT = Path(__file__).resolve().parents[1]

#: The shipped model's architecture: a stateful LSTM, carried along the whole recording (one step
#: per datagram, so it filters the barometer and integrates motion over seconds, and streaming
#: costs one LSTM step plus the MC-dropout head per datagram).
#: The elbow's acceleration takes as much off the validation loss as three to four training stages
#: (``experiments/results/loso_elbow_acceleration.md``).
MODEL = PoseModelConfig(
    arch="lstm", target="sixd", stateful=True, lstm_hidden=192, lstm_layers=2, head_hidden=128, head_layers=2,
    elbow_acceleration=True,
)
#: The shipped model's motion styles. Not ``uniform``: in a mixture it cost 0.9 cm on ``reaching``
#: and helped on only one of two styles left out (``experiments/results/loso_uniform_style.md``).
STYLES = ("reaching", "recorded", "rhythmic")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=ROOT / "watchdemo" / "pose" / "default_model.pt")
    parser.add_argument("--subjects", type=int, default=400, help="training subjects")
    parser.add_argument("--shelf-goals", type=int, default=6, help="reach-and-place demos per training subject")
    parser.add_argument("--val-subjects", type=int, default=12)
    parser.add_argument("--eval-subjects", type=int, default=12)
    parser.add_argument("--epochs", type=int, default=360, help="at most this many epochs (early stopping may end sooner)")
    parser.add_argument("--patience", type=int, default=40, help="stop after this many epochs without a better validation loss")
    parser.add_argument("--minutes", type=float, default=None, help="optional time budget (makes the result depend on the CPU)")
    parser.add_argument("--rows-per-epoch", type=int, default=200_000)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="processes that make the virtual subjects before training (default: one per core)")
    parser.add_argument("--cache", type=Path, default=None,
                        help="keep the virtual subjects made in this directory and read those it holds: a stage "
                             "makes only the subjects the stage before did not (watchdemo.pose.subject_cache)")
    parser.add_argument("--final-lr-fraction", type=float, default=0.05,
                        help="anneal the learning rate along a cosine to this fraction of it at the last epoch")
    parser.add_argument("--styles", nargs="+", default=list(STYLES),
                        help="motion styles of the training subjects' natural motion (default: the shipped model's, "
                             "%(default)s)")
    parser.add_argument("--lstm-hidden", type=int, default=MODEL.lstm_hidden, help="LSTM width (default: the shipped model's)")
    parser.add_argument("--lstm-layers", type=int, default=MODEL.lstm_layers, help="LSTM layers (default: the shipped model's)")
    parser.add_argument("--elbow-acceleration", action=argparse.BooleanOptionalAction, default=MODEL.elbow_acceleration,
                        help="also give the network the elbow's acceleration the watch implies (3 inputs more; "
                             "default: the shipped model's, on; experiments/results/loso_elbow_acceleration.md); "
                             "with --init of a model without them, it goes on from that model with zero weights "
                             "from them")
    parser.add_argument("--init", type=Path, default=None,
                        help="go on training this model file (same architecture) instead of a new one")
    parser.add_argument("--learning-rate", type=float, default=1e-3, help="initial learning rate")
    parser.add_argument("--results", type=Path, default=ROOT / "experiments" / "results" / "default_pose.json",
                        help="where to write the figures")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    spec = SyntheticSpec(shelf_goals=args.shelf_goals, styles=tuple(args.styles))
    train = synthetic_dataset(subject_seeds("train", args.subjects), spec, workers=args.workers, cache=args.cache)
    val = synthetic_dataset(subject_seeds("val", args.val_subjects), spec, workers=args.workers, cache=args.cache)
    training = TrainingConfig(
        rows_per_epoch=args.rows_per_epoch,
        max_epochs=args.epochs,
        patience=args.patience,
        max_minutes=args.minutes,
        batch_size=512,
        learning_rate=args.learning_rate,
        final_lr_fraction=args.final_lr_fraction,
    )
    architecture = dataclasses.replace(
        MODEL, lstm_hidden=args.lstm_hidden, lstm_layers=args.lstm_layers, elbow_acceleration=args.elbow_acceleration
    )
    init = None if args.init is None else PoseModel.load(args.init)[0]
    if init is not None and args.elbow_acceleration and not init.config.elbow_acceleration:
        init = with_elbow_acceleration(init, train)  # starts out predicting what it did
    result = train_pose_model(architecture, train, val, training, init=init)
    metadata = {
        "name": "default",
        "trained_by": "experiments/train_default_pose.py",
        "train_subject_seeds": [0, args.subjects - 1],
        "train_styles": list(args.styles),
        "train_rows": len(train),
        "best_epoch": result.best_epoch,
        "training_seconds": round(result.seconds, 1),
        **({} if args.init is None else {"went_on_from": str(args.init), "learning_rate": args.learning_rate}),
    }
    result.model.save(args.out, metadata)

    predictor = PosePredictor.load(args.out)
    test_seeds = subject_seeds("eval", args.eval_subjects, seed=0)
    tests = {name: synthetic_dataset(test_seeds, spec, workers=args.workers) for name, spec in (
        ("reaching", SyntheticSpec(shelf_goals=0)),
        ("demos", SyntheticSpec(random_seconds=0, shelf_goals=6)),
        ("recorded", SyntheticSpec(shelf_goals=0, styles=("recorded",))),
    )}
    started = time.monotonic()
    report = evaluate(predictor, tests["reaching"], mc_samples=30)
    eval_seconds = time.monotonic() - started
    shelf = evaluate(predictor, tests["demos"], mc_samples=30)
    recorded = evaluate(predictor, tests["recorded"], mc_samples=30)
    summary = {
        "model": str(args.out.relative_to(ROOT)) if args.out.is_relative_to(ROOT) else str(args.out),
        "config": dataclasses.asdict(architecture),
        "training_config": dataclasses.asdict(training),
        **metadata,
        "eval": report["overall"],
        "eval_shelf_demos": shelf["overall"],
        "eval_recorded_style": recorded["overall"],
        "eval_mc_samples": 30,
        "eval_seconds": round(eval_seconds, 1),
        "history": result.history,
    }
    args.results.write_text(json.dumps(summary, indent=1))
    print("natural motion:", json.dumps(report["overall"]))
    print("shelf demos:", json.dumps(shelf["overall"]))
    print("recorded style:", json.dumps(recorded["overall"]))


if __name__ == "__main__":
    main()
