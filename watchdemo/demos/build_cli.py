"""Subcommands ``watchdemo demos build`` (recorded sessions to demonstrations the learners load) and
``watchdemo demos export`` (a demos folder as a Minari or LeRobot dataset)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from watchdemo.core.cli_options import count
from watchdemo.core.errors import UserError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``demos`` and its subcommands ``build`` and ``export`` to ``subparsers``."""
    demos = subparsers.add_parser(
        "demos",
        help="turn recorded sessions into demonstrations for the learners",
        description="Demonstrations from recorded watch sessions.",
    )
    commands = demos.add_subparsers(dest="demos_command", metavar="SUBCOMMAND")
    demos.set_defaults(func=lambda args: _missing(demos))
    build = commands.add_parser(
        "build",
        help="segment sessions into demos, estimate the wrist path, retarget and replay them in the env",
        description=(
            "For each session: find the demos (from its /demo/events markers, else from the markers spoken in "
            "its audio: 'begin recording', 'finish recording', 'delete recording', with a note; else from the rests between placements), "
            "estimate each demo's wrist path with the pose model (mean and MC-dropout spread), "
            "place it in the robot's world with the session's placement, snap its goal onto the shelf board, "
            "resample it to the env's control rate and horizon, and replay it in the env to get "
            "observation-action pairs. Writes DEMOS/trajectories (imitation's format), DEMOS/demos.json (the "
            "manifest) and DEMOS/demos.png (a 3-D plot); prints a table, then one JSON line: "
            '{"demos", "replay_success", "wrist_error_cm" (with --truth), "goals"}.'
        ),
    )
    build.add_argument("sessions", nargs="+", type=Path, metavar="S.mcap", help="recorded session files")
    build.add_argument("--out", required=True, type=Path, metavar="DEMOS", help="folder to write the demonstrations to")
    build.add_argument("--truth", type=Path, action="append", default=None, metavar="T.npz",
                       help="the virtual watch's ground truth of a session (once per session, in order): "
                       "reports the wrist path error against it")
    build.add_argument("--model", type=Path, default=None, metavar="MODEL.pt",
                       help="pose model, or wearmocap-2023-12 for the seed authors' model trained on real people "
                            "(default: the one shipped with the package)")
    build.add_argument("--mc-samples", type=count, default=None, metavar="N",
                       help="MC-dropout samples per datagram for the spread (default: 30; 0 switches dropout off)")
    build.add_argument("--upper-arm", type=float, default=None, metavar="M",
                       help="upper arm length, metres, over what the session metadata says (default: the metadata's, else an adult average)")
    build.add_argument("--lower-arm", type=float, default=None, metavar="M",
                       help="lower arm length, metres, over what the session metadata says (default: the metadata's, else an adult average)")
    build.add_argument("--horizon", type=count, default=None, metavar="STEPS",
                       help="env episode length in control steps (default: the env's, 40); must match training")
    build.add_argument("--no-plot", action="store_true", help="do not draw demos.png")
    build.add_argument("--json", action="store_true", help="print only the JSON line (no table, no notes)")
    build.set_defaults(func=_build)
    export = commands.add_parser(
        "export",
        help="write a demos folder as a Minari or LeRobot (v2.1) dataset",
        description=(
            "Write every demo of a folder from 'demos build' (its replayed episode: the env's observations, "
            "actions, dense rewards, and whether the replay placed the cube) as a dataset. minari: a Minari "
            "dataset 'watchdemo/shelf-place/demos-v0' under DIR (read it with MINARI_DATASETS_PATH=DIR and "
            "minari.load_dataset); lerobot: the LeRobot v2.1 layout in DIR (parquet per episode and meta/), "
            "written with pyarrow, since the lerobot package does not install beside our torch and gymnasium."
        ),
    )
    export.add_argument("demos", type=Path, metavar="DEMOS", help="demos folder from 'watchdemo demos build'")
    export.add_argument("--format", required=True, choices=("minari", "lerobot"), help="dataset format")
    export.add_argument("--out", required=True, type=Path, metavar="DIR", help="folder to write the dataset into")
    export.set_defaults(func=_export)


def _missing(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def _build(args: argparse.Namespace) -> int:
    from watchdemo.demos.dataset import build_demos, summary_table
    from watchdemo.pose.inference import PosePredictor

    if args.truth is not None and len(args.truth) != len(args.sessions):
        raise UserError(f"give --truth once per session: {len(args.sessions)} sessions, {len(args.truth)} truth files")
    if args.out.exists() and not args.out.is_dir():
        raise UserError(f"--out {args.out} exists and is not a folder")
    if any(v is not None and not 0.05 <= v <= 1.0 for v in (args.upper_arm, args.lower_arm)):
        raise UserError("arm lengths must be between 0.05 and 1 m")
    if args.horizon is not None and args.horizon < 10:
        raise UserError("--horizon must be at least 10 control steps")
    demo_set = build_demos(
        args.sessions,
        args.out,
        args.truth,
        predictor=PosePredictor.load(args.model),
        env_kwargs=None if args.horizon is None else {"horizon": args.horizon},
        mc_samples=args.mc_samples,
        arm_lengths_m=(args.upper_arm, args.lower_arm),
        progress=not args.json,
        plot=not args.no_plot,
    )
    if not args.json:
        for note in demo_set.manifest["notes"]:
            print(f"note: {note}", file=sys.stderr)
        print(summary_table(demo_set))
        print(f"wrote {args.out}/ (trajectories/, demos.json{'' if args.no_plot else ', demos.png'})", file=sys.stderr)
    print(json.dumps(demo_set.summary()))
    return 0


def _export(args: argparse.Namespace) -> int:
    from watchdemo.demos.dataset import load_demos
    from watchdemo.demos.export import Episode, export

    demo_set = load_demos(args.demos)
    episodes = [Episode.from_flat(t.obs, t.acts, d["replay_success"]) for t, d in zip(demo_set.trajectories, demo_set.demos)]
    where = export(episodes, args.format, args.out, "demos", 1.0 / demo_set.manifest["env"]["dt"],
                   f"watchdemo demos from {args.demos}")
    print(f"wrote {len(episodes)} demos as a {args.format} dataset: {where}")
    return 0
