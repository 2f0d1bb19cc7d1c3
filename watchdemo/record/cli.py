"""Subcommands ``record`` and ``inspect``: get watch sessions onto disk and look at them."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from pathlib import Path

from watchdemo.core.cli_options import (
    add_placement_options,
    arm_length,
    placement_from_args,
    port_number,
    positive,
)
from watchdemo.core.errors import UserError
from watchdemo.record.protocol import AUDIO_PORT, CONVENTIONS, IMU_PORT

#: ``--app-version`` of ``record`` and ``watch``: which calibration the watch app performs.
APP_VERSION_OPTION = dict(
    choices=CONVENTIONS,
    default="current",
    help="the watch app's release: 'current' (the one to install today: a level hold across the body before "
         "streaming) or 'older' (chest height, then arm stretched forward); stored in the session metadata, it "
         "tells the pose stages how to read the calibration (default: %(default)s)",
)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``record`` and ``inspect`` to ``subparsers``."""
    _register_record(subparsers)
    _register_inspect(subparsers)


# ------------------------------------------------------------------------------------------ record


def _register_record(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "record",
        help="record the watch's UDP stream to an MCAP session file",
        description=(
            "Listen for the watch app's datagrams (IMU on UDP 46000, audio on 65001 with --audio) and write "
            "them to an MCAP file: raw and decoded IMU, audio, counters and the session metadata. Datagrams come "
            "from one watch: the first sender of a valid datagram (address and port) is paired, or those given "
            "with --allow; others are rejected as foreign_source. Bad datagrams are rejected and counted by "
            "reason. Stop with Ctrl-C or SIGTERM; the file is flushed every half second, so even a killed recorder "
            "loses at most about a second, and a full disk stops it in one line with what it had flushed."
        ),
    )
    parser.add_argument("--out", required=True, type=Path, metavar="S.mcap", help="session file to write")
    parser.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    parser.add_argument("--host", default="0.0.0.0", help="address to listen on (default: %(default)s, all)")
    parser.add_argument("--port", type=port_number, default=IMU_PORT, help="IMU port (default: %(default)s)")
    parser.add_argument("--allow", type=allowed_sources, default=(), metavar="ADDR[,ADDR]",
                        help="take datagrams only from these senders: HOST (any port) or HOST:PORT, e.g. the watch's "
                             "192.168.1.23:46000 (default: pair with the first sender of a valid datagram, address and "
                             "port, and reject the others as foreign_source)")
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
        "--wrist",
        "--handedness",
        dest="wrist",
        choices=("left", "right"),
        default="left",
        help="the wrist the watch is worn on, stored as the metadata's handedness (default: %(default)s; the "
             "pose model is made for the left wrist; --handedness is the older name)",
    )
    subject.add_argument("--app-version", **APP_VERSION_OPTION)
    add_placement_options(parser)
    parser.set_defaults(func=_record)


def allowed_sources(text: str):
    """argparse type of ``--allow``: see :func:`watchdemo.record.pairing.parse_allow`."""
    from watchdemo.record.pairing import parse_allow

    try:
        return parse_allow(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _record(args: argparse.Namespace) -> int:
    from watchdemo.record.recorder import Recorder, StatusPrinter

    out: Path = args.out
    check_out(out, args.overwrite)
    audio_port = args.audio_port if args.audio_port is not None else (AUDIO_PORT if args.audio else None)
    metadata = {
        "subject": args.subject,
        "upper_arm_m": args.upper_arm,
        "lower_arm_m": args.lower_arm,
        "handedness": args.wrist,
        "app_version": args.app_version,
        "placement": placement_from_args(args).to_dict(),
    }
    recorder = Recorder(out, metadata, host=args.host, port=args.port, audio_port=audio_port, allow=args.allow)
    host, port = recorder.imu_address
    audio = f", audio on port {recorder.audio_address[1]}" if recorder.audio_address else ""
    senders = "from " + ", ".join(map(str, args.allow)) if args.allow else "pairing with the first sender"
    print(f"recording to {out}: listening on {host}:{port}{audio}, {senders}; Ctrl-C to stop", file=sys.stderr, flush=True)
    status = run_until_stopped(recorder, args.duration, None if args.quiet else StatusPrinter())
    print(f"wrote {out}: {status.line().strip()}", file=sys.stderr)
    return 0


def check_out(out: Path, overwrite: bool) -> None:
    """Refuse, in one line, a session file that exists (unless ``overwrite``) or cannot be made."""
    if out.exists() and not overwrite:
        raise UserError(f"{out} exists; choose another --out or pass --overwrite")
    if not out.parent.is_dir():
        raise UserError(f"cannot write {out}: directory {out.parent} does not exist")


def run_until_stopped(recorder, duration_s: float | None, printer=None):
    """Run ``recorder`` until ``duration_s``, Ctrl-C or SIGTERM (both end it cleanly); its final status."""
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return recorder.run(duration_s, stop, printer)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if printer is not None:
            printer.finish()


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
    from watchdemo.record.inspect import format_summary, summarize
    from watchdemo.record.session_io import read_session

    summary = summarize(read_session(args.session))
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    return 0
