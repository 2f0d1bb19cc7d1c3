"""Subcommands ``record``, ``watch`` and ``inspect``: get watch sessions onto disk and look at them."""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
from pathlib import Path

from watchdemo.demos.placement import DEFAULT_PLACEMENT, Placement
from watchdemo.demos.protocol import AUDIO_PORT, IMU_PORT
from watchdemo.errors import UserError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``record``, ``watch`` and ``inspect`` to ``subparsers``."""
    _register_record(subparsers)
    _register_watch(subparsers)
    _register_inspect(subparsers)


# ----------------------------------------------------------------------------------------- options


def xyz(text: str) -> tuple[float, float, float]:
    """argparse type: ``"X,Y,Z"`` as three finite floats."""
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} is not three comma-separated numbers such as 0.2,0.1,0.45")
    return values  # type: ignore[return-value]


def port_number(text: str) -> int:
    """argparse type: a UDP port, 0..65535 (0: pick a free one)."""
    if not text.isdigit() or int(text) > 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number (0..65535)")
    return int(text)


def host_port(text: str) -> tuple[str, int]:
    """argparse type: ``HOST:PORT``."""
    host, colon, port = text.rpartition(":")
    if not colon or not host or not port.isdigit() or not 0 < int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT, e.g. 127.0.0.1:{IMU_PORT}")
    return host, int(port)


def _number(kind: type, low: float, high: float, what: str):
    """An argparse type for a ``kind`` number in [low, high]."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = None
        if value is None or not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}")
        return value

    return parse


positive = _number(float, 1e-9, math.inf, "a positive number")
probability = _number(float, 0.0, 0.99, "a loss probability in [0, 0.99]")
arm_length = _number(float, 0.05, 1.0, "an arm segment length in metres (0.05..1)")


#: ``--app-version`` of ``record`` and ``watch``: which calibration the watch app performs.
APP_VERSION_OPTION = dict(
    choices=("current", "older"),
    default="current",
    help="the watch app's release: 'current' (the one to install today: a level hold across the body before "
         "streaming) or 'older' (chest height, then arm stretched forward); stored in the session metadata, it "
         "tells the pose stages how to read the calibration (default: %(default)s)",
)


def add_placement_options(parser: argparse.ArgumentParser) -> None:
    """Options that say where the person stood in the env world frame (see :class:`Placement`)."""
    group = parser.add_argument_group("placement in the robot's world (metres, env world frame)")
    default = DEFAULT_PLACEMENT
    group.add_argument("--shoulder", type=xyz, default=default.shoulder, metavar="X,Y,Z",
                       help="left shoulder position (default: %(default)s)")
    group.add_argument("--facing", type=float, default=math.degrees(default.facing_rad), metavar="DEG",
                       help="direction the person faced, degrees about z from the world's +x (default: %(default)s)")
    group.add_argument("--scale", type=positive, default=default.scale,
                       help="scale applied to arm positions before placing them (default: %(default)s)")
    group.add_argument("--offset", type=xyz, default=default.offset, metavar="X,Y,Z",
                       help="offset added after placing (default: %(default)s)")


def placement_from_args(args: argparse.Namespace) -> Placement:
    """The :class:`Placement` given by :func:`add_placement_options`."""
    return Placement(shoulder=args.shoulder, facing_rad=math.radians(args.facing), scale=args.scale, offset=args.offset)


# ------------------------------------------------------------------------------------------ record


def _register_record(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "record",
        help="record the watch's UDP stream to an MCAP session file",
        description=(
            "Listen for the watch app's datagrams (IMU on UDP 46000, audio on 65001 with --audio) and write "
            "them to an MCAP file: raw and decoded IMU, audio, counters and the session metadata. Bad datagrams "
            "are rejected and counted by reason. Stop with Ctrl-C or SIGTERM; the file is flushed every half "
            "second, so even a killed recorder loses at most about a second."
        ),
    )
    parser.add_argument("--out", required=True, type=Path, metavar="S.mcap", help="session file to write")
    parser.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    parser.add_argument("--host", default="0.0.0.0", help="address to listen on (default: %(default)s, all)")
    parser.add_argument("--port", type=port_number, default=IMU_PORT, help="IMU port (default: %(default)s)")
    parser.add_argument("--audio", action="store_true", help=f"also record the microphone stream on port {AUDIO_PORT}")
    parser.add_argument("--audio-port", type=port_number, default=None, metavar="PORT",
                        help=f"record audio on this port (implies --audio; default {AUDIO_PORT})")
    parser.add_argument("--duration", type=positive, default=None, metavar="SEC",
                        help="stop after SEC seconds (default: until Ctrl-C or SIGTERM)")
    parser.add_argument("--quiet", action="store_true", help="no live status line")
    subject = parser.add_argument_group("subject (stored in the session metadata)")
    subject.add_argument("--subject", default="", metavar="NAME", help="who wore the watch")
    subject.add_argument("--upper-arm", type=arm_length, default=None, metavar="M", help="shoulder-to-elbow length, metres")
    subject.add_argument("--lower-arm", type=arm_length, default=None, metavar="M", help="elbow-to-wrist length, metres")
    subject.add_argument(
        "--handedness",
        choices=("left", "right"),
        default="left",
        help="the wrist the watch is worn on (default: %(default)s; the pose model is made for the left wrist)",
    )
    subject.add_argument("--app-version", **APP_VERSION_OPTION)
    add_placement_options(parser)
    parser.set_defaults(func=_record)


def _record(args: argparse.Namespace) -> int:
    from watchdemo.demos.recorder import Recorder, StatusPrinter

    out: Path = args.out
    if out.exists() and not args.overwrite:
        raise UserError(f"{out} exists; choose another --out or pass --overwrite")
    if not out.parent.is_dir():
        raise UserError(f"cannot write {out}: directory {out.parent} does not exist")
    audio_port = args.audio_port if args.audio_port is not None else (AUDIO_PORT if args.audio else None)
    metadata = {
        "subject": args.subject,
        "upper_arm_m": args.upper_arm,
        "lower_arm_m": args.lower_arm,
        "handedness": args.handedness,
        "app_version": args.app_version,
        "placement": placement_from_args(args).to_dict(),
    }
    recorder = Recorder(out, metadata, host=args.host, port=args.port, audio_port=audio_port)
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    host, port = recorder.imu_address
    audio = f", audio on port {recorder.audio_address[1]}" if recorder.audio_address else ""
    print(f"recording to {out}: listening on {host}:{port}{audio}; Ctrl-C to stop", file=sys.stderr, flush=True)
    printer = None if args.quiet else StatusPrinter()
    try:
        status = recorder.run(args.duration, stop, printer)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if printer is not None:
        printer.finish()
    print(f"wrote {out}: {status.line().strip()}", file=sys.stderr)
    return 0


# ------------------------------------------------------------------------------------------- watch


def _register_watch(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "watch",
        help="the virtual watch: stream a simulated arm over UDP like the real app",
        description=(
            "Simulate a person wearing the watch (on the left wrist unless --wrist right) and stream the app's "
            "datagrams over UDP in real time: from the end of the app's calibration (a level hold across the body; "
            "--app-version older: chest height, then arm forward), natural random arm motion (--motion random) or "
            "reach-and-place movements to shelf goals (--goal X,Y,Z, repeatable, or --goals demo for the six "
            "demo goals), resting still between them."
        ),
    )
    parser.add_argument("--to", type=host_port, default=("127.0.0.1", IMU_PORT), metavar="HOST:PORT",
                        help=f"where to send the IMU datagrams (default: 127.0.0.1:{IMU_PORT})")
    motion = parser.add_mutually_exclusive_group()
    motion.add_argument("--task", choices=("shelf",), default=None, help="place a cube on shelf goals")
    motion.add_argument("--motion", choices=("random",), default=None, help="natural random arm motion (the default)")
    parser.add_argument("--goal", type=xyz, action="append", default=None, metavar="X,Y,Z",
                        help="a shelf goal in the env world frame, metres (repeat for several; implies --task shelf)")
    parser.add_argument("--goals", default=None, metavar="SET",
                        help="a named goal set, e.g. demo (implies --task shelf)")
    parser.add_argument("--seconds", type=positive, default=None, metavar="SEC",
                        help="length of the random motion (default: 60); a shelf task's length follows its goals")
    parser.add_argument("--seed", type=int, default=0, help="seed of the simulated person and motion (default: %(default)s)")
    parser.add_argument("--wrist", choices=("left", "right"), default="left",
                        help="the wrist the simulated person wears the watch on (default: %(default)s; the pose "
                             "model refuses the right)")
    parser.add_argument("--loss", type=probability, default=0.0, metavar="P",
                        help="drop each IMU datagram with probability P (default: %(default)s)")
    parser.add_argument("--speed", type=positive, default=1.0, metavar="K",
                        help="play K times faster than real time (default: %(default)s)")
    parser.add_argument("--truth", type=Path, default=None, metavar="FILE.npz",
                        help="write the true arm trajectory (shoulder, elbow, wrist, orientations, times) here")
    parser.add_argument("--audio", action="store_true", help="also stream a quiet tone to the audio port")
    parser.add_argument("--audio-port", type=port_number, default=AUDIO_PORT, metavar="PORT",
                        help="audio port on the --to host (default: %(default)s)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--app-version", **APP_VERSION_OPTION)
    add_placement_options(parser)
    parser.set_defaults(func=_watch)


def _watch_goals(args: argparse.Namespace):
    """The shelf goals asked for, or ``None`` for random motion."""
    import numpy as np

    shelf = args.task == "shelf" or args.goal is not None or args.goals is not None
    if not shelf:
        return None
    if args.motion == "random":
        raise UserError("--motion random takes no --goal or --goals")
    if args.seconds is not None:
        raise UserError("--seconds sets the length of random motion; a shelf task's length follows its goals")
    if args.goal is not None and args.goals is not None:
        raise UserError("give either --goal X,Y,Z or --goals SET, not both")
    if args.goals is not None:
        from watchdemo.envs.goals import goal_set

        return goal_set(args.goals)
    if args.goal is None:
        raise UserError("--task shelf needs goals: --goal X,Y,Z (repeatable) or --goals demo")
    return np.array(args.goal, dtype=float)


def _watch(args: argparse.Namespace) -> int:
    from watchdemo.demos.virtual_watch import resolve_udp, stream_session
    from watchdemo.pose.virtual_session import make_session

    goals = _watch_goals(args)
    if args.truth is not None and not args.truth.parent.is_dir():
        raise UserError(f"cannot write {args.truth}: directory {args.truth.parent} does not exist")
    resolve_udp(*args.to)  # fail before simulating if the host is unknown
    session = make_session(
        task="random" if goals is None else "shelf",
        goals_world=goals,
        seconds=args.seconds,
        placement=placement_from_args(args),
        seed=args.seed,
        wrist=args.wrist,
        app_version=args.app_version,
    )
    if args.truth is not None:
        try:
            session.save_truth(args.truth)
        except OSError as error:
            raise UserError(f"cannot write {args.truth}: {error.strerror or error}") from None
    host, port = args.to
    duration = session.send_time_s[-1] / args.speed if len(session.send_time_s) else 0.0
    print(f"streaming {len(session.fields)} datagrams ({duration:.1f} s) to {host}:{port}", file=sys.stderr, flush=True)
    stop = threading.Event()
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        report = stream_session(
            session,
            args.to,
            speed=args.speed,
            loss=args.loss,
            seed=args.seed,
            audio_to=(host, args.audio_port) if args.audio else None,
            progress=not args.quiet,
            stop=stop,
        )
    finally:
        signal.signal(signal.SIGTERM, previous)
    audio = f", {report.audio_sent} audio datagrams" if args.audio else ""
    print(f"sent {report.sent} datagrams ({report.dropped} dropped{audio}) in {report.seconds:.1f} s", file=sys.stderr)
    return 0


# ----------------------------------------------------------------------------------------- inspect


def _register_inspect(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "inspect",
        help="summarise a session file",
        description=(
            "Print a session's duration, sample count, mean rate, gaps over 100 ms, rejected datagrams by reason, "
            "calibration, placement and channels. Reads files cut short by a crash too."
        ),
    )
    parser.add_argument("session", type=Path, metavar="S.mcap", help="session file")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.set_defaults(func=_inspect)


def _inspect(args: argparse.Namespace) -> int:
    from watchdemo.demos.inspect import format_summary, summarize
    from watchdemo.demos.session_io import read_session

    summary = summarize(read_session(args.session))
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    return 0
