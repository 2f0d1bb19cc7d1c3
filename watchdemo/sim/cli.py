"""Subcommand ``watch``: the virtual watch, a simulated person streaming like the real app."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from watchdemo.core.cli_options import (
    add_placement_options,
    placement_from_args,
    port_number,
    positive,
    probability,
    xyz,
)
from watchdemo.core.errors import UserError
from watchdemo.record.cli import APP_VERSION_OPTION
from watchdemo.record.protocol import AUDIO_PORT, IMU_PORT
from watchdemo.sim.speech import NOISE_KINDS, VOICES


def host_port(text: str) -> tuple[str, int]:
    """argparse type: ``HOST:PORT``."""
    host, colon, port = text.rpartition(":")
    if not colon or not host or not port.isdigit() or not 0 < int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT, e.g. 127.0.0.1:{IMU_PORT}")
    return host, int(port)


def said(text: str) -> list[tuple[float, str]]:
    """argparse type: ``T:PHRASE,T:PHRASE``, e.g. ``2.0:stop,5.5:follow me`` (seconds from the stream's start)."""
    phrases = []
    for item in text.split(","):
        t, colon, phrase = item.partition(":")
        try:
            seconds = float(t)
        except ValueError:
            seconds = -1.0
        if not colon or not phrase.strip() or not seconds >= 0.0:
            raise argparse.ArgumentTypeError(f"{item!r} is not SECONDS:PHRASE, e.g. 2.0:stop,5.5:follow me")
        phrases.append((seconds, phrase.strip()))
    return phrases


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``watch`` to ``subparsers``."""
    _register_watch(subparsers)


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
    parser.add_argument("--task", "--motion", dest="task", choices=("random", "shelf"), default=None,
                        help="natural random arm motion (the default) or placing a cube on shelf goals; "
                             "--task shelf and --motion random both read well")
    parser.add_argument("--goal", type=xyz, action="append", default=None, metavar="X,Y,Z",
                        help="a shelf goal in the env world frame, metres (repeat for several; implies --task shelf)")
    parser.add_argument("--goals", default=None, metavar="SET",
                        help="a named goal set, e.g. demo (implies --task shelf)")
    parser.add_argument("--seconds", type=positive, default=None, metavar="SEC",
                        help="length of the random motion (default: 60); a shelf task's length follows its goals")
    parser.add_argument("--seed", type=int, default=0, help="seed of the simulated person and motion (default: %(default)s)")
    parser.add_argument("--style", default="reaching",
                        help="how the random motion goes: the hand to places (reaching), postures drawn like the seed "
                             "authors' recorded people (recorded), rhythmic bouts of waving, wiping, stirring and "
                             "hammering (rhythmic), or postures drawn uniformly over the joints' range (uniform) "
                             "(default: %(default)s)")
    parser.add_argument("--wrist", choices=("left", "right"), default="left",
                        help="the wrist the simulated person wears the watch on (default: %(default)s; the pose "
                             "model refuses the right)")
    parser.add_argument("--loss", type=probability, default=0.0, metavar="P",
                        help="drop each IMU datagram with probability P (default: %(default)s)")
    parser.add_argument("--speed", type=positive, default=1.0, metavar="K",
                        help="play K times faster than real time (default: %(default)s)")
    parser.add_argument("--truth", type=Path, default=None, metavar="FILE.npz",
                        help="write the true arm trajectory (shoulder, elbow, wrist, orientations, times) here")
    parser.add_argument("--audio", action="store_true",
                        help="also stream the microphone to the audio port: room noise, and what --say says")
    parser.add_argument("--audio-port", type=port_number, default=AUDIO_PORT, metavar="PORT",
                        help="audio port on the --to host (default: %(default)s)")
    voice = parser.add_argument_group("the virtual person's voice (espeak-ng or flite; implies --audio)")
    voice.add_argument("--say", type=said, default=None, metavar="T:PHRASE,...",
                       help="phrases to say and when, seconds from the stream's start, e.g. '2.0:stop,5.5:follow me'")
    voice.add_argument("--say-markers", action="store_true",
                       help="a shelf task: say the demo markers ('begin recording' before each placement, 'finish recording' after)")
    voice.add_argument("--voice", choices=VOICES, default="en-us", help="espeak-ng voice, or flite:slt|rms|awb|kal16 (default: %(default)s)")
    voice.add_argument("--speech-rate", type=int, default=160, metavar="WPM",
                       help="speaking rate, words per minute (default: %(default)s)")
    voice.add_argument("--snr", type=float, default=20.0, metavar="DB",
                       help="speech-to-noise ratio in the recogniser's band, dB (default: %(default)s)")
    voice.add_argument("--noise", choices=NOISE_KINDS, default="pink", help="background noise (default: %(default)s)")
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
    if args.task == "random":
        raise UserError("random motion (--motion random) takes no --goal or --goals")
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
    from watchdemo.sim.virtual_session import MOTION_STYLES, make_session
    from watchdemo.sim.virtual_watch import resolve_udp, stream_session

    if args.style not in MOTION_STYLES:
        raise UserError(f"unknown --style {args.style}: choose from {', '.join(MOTION_STYLES)}")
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
        style=args.style,
    )
    if args.truth is not None:
        session.save_truth(args.truth)
    audio = _microphone(args, session)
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
            audio_to=(host, args.audio_port) if audio is not None else None,
            audio=audio,
            progress=not args.quiet,
            stop=stop,
        )
    finally:
        signal.signal(signal.SIGTERM, previous)
    sound = f", {report.audio_sent} audio datagrams" if audio is not None else ""
    print(f"sent {report.sent} datagrams ({report.dropped} dropped{sound}) in {report.seconds:.1f} s", file=sys.stderr)
    return 0


def _microphone(args: argparse.Namespace, session):
    """The microphone track to stream (int16 at 44 kHz), or ``None`` without --audio, --say or --say-markers."""
    from watchdemo.sim.speech import Utterance, marker_utterances, speech_track

    if not (args.audio or args.say or args.say_markers):
        return None
    if args.say_markers and not session.events:
        raise UserError("--say-markers needs a shelf task (--goals or --goal): random motion has no demos to mark")
    if not 80 <= args.speech_rate <= 450:
        raise UserError(f"--speech-rate must be 80 to 450 words per minute, got {args.speech_rate}")
    said = [Utterance(t, phrase, args.voice, args.speech_rate) for t, phrase in args.say or ()]
    if args.say_markers:
        said += marker_utterances(session.events, args.voice, args.speech_rate)
    seconds = float(session.send_time_s[-1]) if len(session.send_time_s) else 0.0
    return speech_track(said, seconds, snr_db=args.snr, noise_kind=args.noise, seed=args.seed)
