"""Subcommand ``voice``: the spoken commands in a WAV file or a session's audio, to check a microphone."""

from __future__ import annotations

import argparse
import json
import wave
from pathlib import Path

import numpy as np

from watchdemo.core.errors import UserError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``voice`` to ``subparsers``."""
    from watchdemo.record.voice import COMMANDS, MARKERS

    parser = subparsers.add_parser(
        "voice",
        help="print the voice commands heard in a WAV file or a session's audio",
        description=(
            "Recognise the spoken commands (" + ", ".join(COMMANDS) + ") and recording markers ("
            + ", ".join(MARKERS) + ") offline with pocketsphinx, in a mono 16-bit WAV file of any rate or in "
            "a session recorded with `watchdemo record --audio`. Prints one line per phrase heard; with --json, "
            'one JSON line last: {"commands": [{"t": SECONDS_FROM_START, "command": ...}], "seconds": DURATION}.'
        ),
    )
    parser.add_argument("source", type=Path, metavar="FILE.wav|S.mcap", help="a WAV file or a session file")
    parser.add_argument("--json", action="store_true", help="print the JSON line last")
    parser.set_defaults(func=_voice)


def read_wav(path: Path) -> tuple[np.ndarray, int]:
    """A mono 16-bit PCM WAV file's samples and rate; :class:`UserError` for anything else."""
    try:
        with wave.open(str(path), "rb") as wav:
            channels, width, rate = wav.getnchannels(), wav.getsampwidth(), wav.getframerate()
            if channels != 1 or width != 2:
                raise UserError(
                    f"{path}: {channels} channel(s) of {8 * width}-bit samples; give mono 16-bit PCM "
                    "(e.g. sox IN.wav -c 1 -b 16 OUT.wav)"
                )
            data = wav.readframes(wav.getnframes())
    except (wave.Error, EOFError) as error:
        raise UserError(f"{path}: not a PCM WAV file ({error})") from None
    except OSError as error:
        raise UserError(f"cannot read {path}: {error.strerror or error}") from None
    return np.frombuffer(data, dtype="<i2").astype(np.int16), rate


def _voice(args: argparse.Namespace) -> int:
    from watchdemo.record import protocol
    from watchdemo.record.session_io import read_session
    from watchdemo.record.voice import hear, session_heard

    source: Path = args.source
    if not source.is_file():
        raise UserError(f"{source}: no such file")
    if source.suffix.lower() == ".wav":
        samples, rate = read_wav(source)
        seconds = len(samples) / rate
        heard = [(h.start_s, h) for h in hear(samples, rate)]
    else:
        session = read_session(source)
        if len(session.audio) == 0:
            raise UserError(f"{source}: the session has no audio (record it with `watchdemo record --audio`)")
        start_ns = int(session.audio_time_ns[0])
        # The host's clock, as the IMU's receive times: seconds from the first audio sample.
        seconds = (int(session.audio_time_ns[-1]) - start_ns) / 1e9 + 1.0 / protocol.AUDIO_SAMPLE_RATE_HZ
        heard = [((begin - start_ns) / 1e9, h) for h, begin, _ in session_heard(session)]
    for t, h in heard:
        print(f"{t:8.2f} s  {h.phrase:<16} (lasts {h.end_s - h.start_s:.2f} s, confidence {h.margin:.1f})")
    print(f"heard {len(heard)} phrase(s) in {seconds:.1f} s of audio")
    if args.json:
        print(json.dumps({"commands": [{"t": round(t, 3), "command": h.phrase} for t, h in heard], "seconds": round(seconds, 3)}))
    return 0
