"""Subcommands ``watchdemo pose train | eval | run | bench | export``: the arm-pose stage."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from watchdemo.core.cli_options import count, positive_int
from watchdemo.core.errors import UserError

if TYPE_CHECKING:
    from watchdemo.pose.synthetic import SyntheticSpec

TARGET_CHOICES = ("sixd", "quat", "xyz", "polar")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``pose`` and its subcommands to ``subparsers``."""
    pose = subparsers.add_parser(
        "pose",
        help="arm pose from the watch: train, evaluate, run on sessions, benchmark",
        description=(
            "The arm-pose model: an LSTM over windows of watch datagrams predicting upper- and lower-arm "
            "rotations (6-D representation), with Monte Carlo dropout for uncertainty. A trained default "
            "model ships with the package; every command uses it unless given --model."
        ),
    )
    commands = pose.add_subparsers(dest="pose_command", metavar="SUBCOMMAND")
    pose.set_defaults(func=lambda args: _missing(pose))
    _register_train(commands)
    _register_eval(commands)
    _register_run(commands)
    _register_bench(commands)
    _register_export(commands)


def _missing(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not value > 0 or not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number")
    return value


def _model_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", type=Path, default=None, metavar="MODEL.pt",
                        help="pose model file, or wearmocap-2023-12 for the seed authors' model trained on real "
                             "people (default: the model shipped with the package)")


def _data_options(parser: argparse.ArgumentParser, subjects: int, what: str) -> None:
    group = parser.add_argument_group("data")
    group.add_argument("--data", choices=("synthetic", "csv"), default="synthetic",
                       help="virtual subjects, or CSV files in the seed authors' format (default: %(default)s)")
    group.add_argument("--csv", type=Path, nargs="+", default=None, metavar="PATH",
                       help="CSV files or directories of them (with --data csv); one subject per file")
    group.add_argument("--subjects", type=positive_int, default=subjects,
                       help=f"virtual {what} subjects (default: %(default)s)")
    group.add_argument("--seconds", type=_positive, default=90.0,
                       help="seconds of natural random motion per virtual subject (default: %(default)s)")
    group.add_argument("--styles", nargs="+", default=["reaching"], metavar="STYLE",
                       help="how the virtual subjects move: reaching (the hand to places), recorded (postures drawn like "
                            "the seed authors' recorded people), rhythmic (waving, wiping, stirring, hammering), uniform "
                            "(postures drawn uniformly over the joints' range), or several, the subjects split evenly "
                            "(default: reaching)")
    group.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1,
                       help="processes that make the virtual subjects (default: one per core, %(default)s)")
    group.add_argument("--cache", type=Path, default=None, metavar="DIR",
                       help="keep the virtual subjects made in DIR and read those it holds instead of making them "
                            "again (it may be deleted at any time)")


def _synthetic_spec(args: argparse.Namespace, shelf_goals: int) -> SyntheticSpec:
    """The virtual subjects' recordings the data options ask for."""
    from watchdemo.pose.synthetic import SyntheticSpec
    from watchdemo.sim.virtual_session import MOTION_STYLES

    unknown = sorted(set(args.styles) - set(MOTION_STYLES))
    if unknown:
        raise UserError(f"unknown motion style {', '.join(unknown)}: choose from {', '.join(MOTION_STYLES)}")
    return SyntheticSpec(random_seconds=args.seconds, shelf_goals=shelf_goals, styles=tuple(args.styles))


def _threads(args: argparse.Namespace) -> None:
    import torch

    torch.set_num_threads(args.threads)


# ------------------------------------------------------------------------------------------- train


def _register_train(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "train",
        help="train a pose model on virtual subjects or the seed authors' CSV data",
        description=(
            "Train a pose model. Synthetic data: virtual subjects from the training seed range doing natural "
            "random motion and reach-and-place demos, early stopping on separate validation subjects. CSV data: "
            "one subject per file; the last fifth of the files (at least one) validates. Paper defaults: MAE "
            "loss, Adam at 1e-3, early stopping after 10 epochs without improvement, a windowed LSTM. The "
            "shipped model's first training stage is --stateful --hidden 192 --elbow-acceleration --subjects 400 "
            "--styles reaching recorded rhythmic --shelf-goals 6 --epochs 360 --patience 40 --final-lr-fraction 0.05; seven more "
            "go on from it on 400 more subjects each, up to 3,200 (experiments/train_default_pose.py --init)."
        ),
    )
    parser.add_argument("--out", type=Path, required=True, metavar="MODEL.pt", help="model file to write")
    _data_options(parser, subjects=100, what="training")
    parser.add_argument("--shelf-goals", type=count, default=3,
                        help="reach-and-place demos per virtual subject (default: %(default)s)")
    parser.add_argument("--val-subjects", type=positive_int, default=10, help="virtual validation subjects (default: %(default)s)")
    model = parser.add_argument_group("model")
    model.add_argument("--arch", choices=("lstm", "ff"), default="lstm", help="network (default: %(default)s)")
    model.add_argument("--target", choices=TARGET_CHOICES, default="sixd", help="prediction target (default: %(default)s)")
    model.add_argument("--window", type=positive_int, default=8, help="datagrams per LSTM window (default: %(default)s)")
    model.add_argument("--stateful", action="store_true",
                       help="LSTM that carries its state along the whole recording instead of windows (as the default model)")
    model.add_argument("--hidden", type=positive_int, default=64, help="LSTM units per layer (default: %(default)s)")
    model.add_argument("--no-arm-lengths", action="store_true", help="do not give the arm lengths as inputs")
    model.add_argument("--elbow-acceleration", action="store_true",
                       help="also give the elbow's acceleration that the watch implies as inputs (3 more)")
    fit = parser.add_argument_group("optimisation")
    fit.add_argument("--epochs", type=positive_int, default=200, help="at most this many epochs (default: %(default)s)")
    fit.add_argument("--patience", type=positive_int, default=10, help="stop after this many epochs without improvement (default: %(default)s)")
    fit.add_argument("--lr", type=_positive, default=1e-3, help="Adam learning rate (default: %(default)s)")
    fit.add_argument("--final-lr-fraction", type=_positive, default=None, metavar="F",
                     help="anneal the learning rate along a cosine to F times --lr at --epochs (default: constant)")
    fit.add_argument("--batch-size", type=positive_int, default=512, help="(default: %(default)s)")
    fit.add_argument("--rows-per-epoch", type=positive_int, default=200_000, help="windows per epoch (default: %(default)s)")
    fit.add_argument("--minutes", type=_positive, default=None, help="stop after this many minutes of training")
    fit.add_argument("--seed", type=int, default=0, help="seed of the initialisation and batches (default: %(default)s)")
    fit.add_argument("--threads", type=positive_int, default=1, help="CPU threads for torch (default: %(default)s)")
    parser.set_defaults(func=_train)


def _train(args: argparse.Namespace) -> int:
    import dataclasses

    from watchdemo.pose.models import PoseModelConfig
    from watchdemo.pose.training import TrainingConfig, train_pose_model

    _threads(args)
    if args.out.exists() and args.out.is_dir():
        raise UserError(f"--out {args.out} is a directory; give a file name such as model.pt")
    if not args.out.parent.is_dir():
        raise UserError(f"cannot write {args.out}: directory {args.out.parent} does not exist")
    if args.arch == "ff":
        if args.stateful:
            raise UserError("--stateful needs --arch lstm: the feed-forward network sees one datagram at a time")
        model_config = PoseModelConfig.paper_ff(args.target)
    else:
        model_config = PoseModelConfig(
            target=args.target, window=args.window, stateful=args.stateful, lstm_hidden=args.hidden
        )
    model_config = dataclasses.replace(
        model_config, with_arm_lengths=not args.no_arm_lengths, elbow_acceleration=args.elbow_acceleration
    )
    train, val = _training_data(args)
    training = TrainingConfig(
        learning_rate=args.lr, batch_size=args.batch_size, max_epochs=args.epochs, patience=args.patience,
        rows_per_epoch=args.rows_per_epoch, max_minutes=args.minutes, seed=args.seed,
        final_lr_fraction=args.final_lr_fraction,
    )
    try:
        result = train_pose_model(model_config, train, val, training)
    except ValueError as error:  # e.g. recordings shorter than a stateful training chunk
        raise UserError(f"cannot train on these data: {error}") from None
    metadata = {"name": args.out.stem, "data": args.data, "train_rows": len(train), "best_epoch": result.best_epoch}
    result.model.save(args.out, metadata)
    best = result.history[result.best_epoch]
    print(f"wrote {args.out}: best epoch {result.best_epoch} (validation MAE {best['val_loss']:.4f}), "
          f"{len(result.history)} epochs in {result.seconds:.0f} s")
    return 0


def _training_data(args: argparse.Namespace):
    from watchdemo.pose.synthetic import subject_seeds, synthetic_dataset

    if args.data == "csv":
        from watchdemo.pose.wearmocap import import_csv_files

        data = import_csv_files(_csv_paths(args))
        subjects = sorted(set(data.subject.tolist()))
        if len(subjects) < 2:
            raise UserError("training on CSV data needs at least two files (subjects): one is held out for validation")
        held_out = subjects[-max(1, len(subjects) // 5):]
        return data.select_subjects(held_out, exclude=True), data.select_subjects(held_out)
    spec = _synthetic_spec(args, args.shelf_goals)
    train = synthetic_dataset(subject_seeds("train", args.subjects), spec, workers=args.workers, cache=args.cache)
    val = synthetic_dataset(subject_seeds("val", args.val_subjects), spec, workers=args.workers, cache=args.cache)
    return train, val


def _csv_paths(args: argparse.Namespace) -> list[Path]:
    if not args.csv:
        raise UserError("--data csv needs --csv PATH (files or directories in the seed authors' format)")
    return args.csv


# -------------------------------------------------------------------------------------------- eval


def _register_eval(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "eval",
        help="wrist and elbow error of a pose model on held-out subjects",
        description=(
            "Evaluate a pose model against ground truth: mean, median and RMSE of wrist, elbow and combined "
            "((wrist + elbow) / 2) error in cm, overall and per subject, plus an error histogram (--plots). "
            "Synthetic data makes fresh virtual subjects doing natural random motion from --seed, from a seed "
            "range that training never uses; the calibration holds are not scored."
        ),
    )
    _model_option(parser)
    _data_options(parser, subjects=10, what="evaluation")
    parser.add_argument("--seed", type=count, default=0, help="which draw of held-out virtual subjects (default: %(default)s)")
    parser.add_argument("--mc-samples", type=count, default=30, help="MC dropout samples per datagram; 0: dropout off (default: %(default)s)")
    parser.add_argument("--plots", type=Path, default=None, metavar="DIR", help="write the error histogram here")
    parser.add_argument("--json", action="store_true", help="print the metrics as one JSON line last")
    parser.add_argument("--threads", type=positive_int, default=1, help="CPU threads for torch (default: %(default)s)")
    parser.set_defaults(func=_eval)


def _eval(args: argparse.Namespace) -> int:
    from watchdemo.pose.evaluation import evaluate, plot_error_histogram
    from watchdemo.pose.inference import PosePredictor

    _threads(args)
    import torch

    torch.manual_seed(args.seed)  # the MC-dropout samples too: the same command gives the same figures
    predictor = PosePredictor.load(args.model)
    if args.data == "csv":
        from watchdemo.pose.wearmocap import import_csv_files

        data = import_csv_files(_csv_paths(args))
    else:
        from watchdemo.pose.synthetic import subject_seeds, synthetic_dataset

        seeds = subject_seeds("eval", args.subjects, seed=args.seed)
        data = synthetic_dataset(seeds, _synthetic_spec(args, shelf_goals=0), workers=args.workers, cache=args.cache)
    report = evaluate(predictor, data, mc_samples=args.mc_samples)
    overall = report["overall"]
    print(f"{'subject':>10} {'wrist':>8} {'elbow':>8} {'combined':>9}  (mean error, cm)")
    for subject, summary in report["per_subject"].items():
        print(f"{subject:>10} {summary['wrist_mean_cm']:8.2f} {summary['elbow_mean_cm']:8.2f} {summary['combined_mean_cm']:9.2f}")
    print(f"{'all':>10} {overall['wrist_mean_cm']:8.2f} {overall['elbow_mean_cm']:8.2f} {overall['combined_mean_cm']:9.2f}"
          f"  median wrist {overall['wrist_median_cm']:.2f}, elbow {overall['elbow_median_cm']:.2f};"
          f" RMSE wrist {overall['wrist_rmse_cm']:.2f}, elbow {overall['elbow_rmse_cm']:.2f}; n={overall['n_samples']}")
    if args.plots is not None:
        args.plots.mkdir(parents=True, exist_ok=True)
        path = args.plots / "pose_error_histogram.png"
        plot_error_histogram(report["wrist_error_m"], report["elbow_error_m"], path)
        print(f"wrote {path}")
    if args.json:
        print(json.dumps(overall))
    return 0


# --------------------------------------------------------------------------------------------- run


def _register_run(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "run",
        help="add the estimated arm pose to a session file (/pose channels)",
        description=(
            "Estimate the arm pose at every IMU datagram of a session and write /pose/arm (wrist and elbow "
            "mean, spread, multimodality, also in the env world frame), optionally /pose/samples, and a "
            "Foxglove SceneUpdate /pose/scene with the body frame's transform /pose/tf. The calibration is "
            "the watch's own, or found in the recording's calibration holds. Arm lengths come from the "
            "options, else the session metadata, else adult averages."
        ),
    )
    parser.add_argument("session", type=Path, metavar="S.mcap", help="session file")
    parser.add_argument("--out", type=Path, default=None, metavar="OUT.mcap", help="write here instead of rewriting S.mcap")
    _model_option(parser)
    parser.add_argument("--mc-samples", type=count, default=30, help="MC dropout samples per datagram (default: %(default)s)")
    parser.add_argument("--samples", action="store_true", help="also write the MC samples (/pose/samples)")
    parser.add_argument("--upper-arm", type=_positive, default=None, metavar="M", help="shoulder-to-elbow length, metres")
    parser.add_argument("--lower-arm", type=_positive, default=None, metavar="M", help="elbow-to-wrist length, metres")
    parser.add_argument("--threads", type=positive_int, default=1, help="CPU threads for torch (default: %(default)s)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import time

    from watchdemo.pose.inference import PosePredictor
    from watchdemo.pose.run import run_pose

    _threads(args)
    if args.out is not None and not args.out.parent.is_dir():
        raise UserError(f"cannot write {args.out}: directory {args.out.parent} does not exist")
    started = time.monotonic()
    predictor = PosePredictor.load(args.model)
    report = run_pose(
        args.session, args.out, predictor, mc_samples=args.mc_samples, samples=args.samples,
        upper_arm_m=args.upper_arm, lower_arm_m=args.lower_arm, progress=not args.quiet,
    )
    print(f"wrote /pose channels for {report.datagrams} datagrams to {report.path} in {time.monotonic() - started:.1f} s "
          f"(calibration: {report.calibration_source}; arms {report.upper_arm_m:.3f} / {report.lower_arm_m:.3f} m; "
          f"{100 * report.multimodal_share:.1f}% multimodal)")
    for note in (*report.calibration_notes, *([report.loss_note] if report.loss_note else [])):
        print(f"note: {note}", file=sys.stderr)
    return 0


# ------------------------------------------------------------------------------------------- bench


def _register_bench(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "bench",
        help="streaming throughput and latency of the pose model",
        description=(
            "Feed a virtual watch's datagrams to the streaming predictor one at a time, as live use does, and "
            "report predictions per second and the latency percentiles of one prediction (MC samples included)."
        ),
    )
    _model_option(parser)
    parser.add_argument("--mc-samples", type=count, default=150, help="MC dropout samples per prediction (default: %(default)s)")
    parser.add_argument("--seconds", type=_positive, default=20.0, help="seconds of virtual watch data to stream (default: %(default)s)")
    parser.add_argument("--threads", type=positive_int, default=1, help="CPU threads for torch (default: %(default)s)")
    parser.add_argument("--json", action="store_true", help="print the figures as one JSON line last")
    parser.set_defaults(func=_bench)


def _bench(args: argparse.Namespace) -> int:
    from watchdemo.pose.benchmark import benchmark_streaming
    from watchdemo.pose.inference import PosePredictor
    from watchdemo.sim.virtual_session import make_session

    _threads(args)
    predictor = PosePredictor.load(args.model)
    session = make_session(task="random", seconds=args.seconds, seed=12345)
    figures = benchmark_streaming(
        predictor, session.fields, session.subject.upper_arm_m, session.subject.lower_arm_m, args.mc_samples
    )
    print(f"{figures['hz']:.0f} predictions/s with {figures['mc_samples']} MC samples each; latency p50 "
          f"{figures['p50_ms']:.2f} ms, p99 {figures['p99_ms']:.2f} ms over {figures['n_predictions']} predictions")
    if args.json:
        print(json.dumps(figures))
    return 0


# ------------------------------------------------------------------------------------------ export


def _register_export(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "export",
        help="write virtual subjects' data as CSV files in the seed authors' format",
        description=(
            "Simulate virtual subjects and write one CSV file per recording in the seed authors' watch-only "
            "format (their left-handed Y-up frame), so their tools, or `pose train --data csv`, can use it."
        ),
    )
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="directory to write the CSV files to")
    parser.add_argument("--subjects", type=positive_int, default=5, help="virtual subjects (default: %(default)s)")
    parser.add_argument("--seconds", type=_positive, default=60.0, help="seconds of random motion each (default: %(default)s)")
    parser.add_argument("--shelf-goals", type=count, default=0, help="reach-and-place demos each (default: %(default)s)")
    parser.add_argument("--split", choices=("train", "val", "eval"), default="train",
                        help="seed range the subjects come from (default: %(default)s)")
    parser.set_defaults(func=_export)


def _export(args: argparse.Namespace) -> int:
    from watchdemo.pose.synthetic import SyntheticSpec, subject_seeds, synthetic_dataset
    from watchdemo.pose.wearmocap import export_csv

    if args.out.exists() and not args.out.is_dir():
        raise UserError(f"--out {args.out} is a file; give a directory")
    seeds = subject_seeds(args.split, args.subjects)
    data = synthetic_dataset(seeds, SyntheticSpec(random_seconds=args.seconds, shelf_goals=args.shelf_goals))
    paths = export_csv(data, args.out)
    print(f"wrote {len(paths)} CSV files ({len(data)} rows) to {args.out}")
    return 0
