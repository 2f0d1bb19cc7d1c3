"""The virtual watch: stream a simulated session over UDP exactly as the real watch app does.

Each row of ``session.fields`` becomes one 112-byte big-endian datagram, sent at
``session.send_time_s`` (scaled by ``speed``) to the IMU port; optionally a microphone track (room
noise, and what the virtual person says: :mod:`watchdemo.sim.speech`) goes to the audio port in
2048-byte datagrams at 44 kHz, as the app's microphone stream. Unlike the app, the sending socket is
not bound to port 46000, so a recorder on the same machine can have that port.
"""

from __future__ import annotations

import contextlib
import dataclasses
import socket
import threading
import time
from typing import Protocol

import numpy as np

from watchdemo.core.errors import UserError
from watchdemo.record import protocol

class StreamableSession(Protocol):
    """What :func:`stream_session` needs of a session (``VirtualSession`` has it)."""

    fields: np.ndarray  # (N, 28) datagram fields in protocol order
    send_time_s: np.ndarray  # (N,) seconds from the stream start


@dataclasses.dataclass(frozen=True)
class StreamReport:
    """What :func:`stream_session` did.

    Attributes:
        sent: IMU datagrams sent.
        dropped: IMU datagrams withheld to simulate loss.
        audio_sent: audio datagrams sent.
        seconds: wall-clock time the stream took.
        dropped_mask: ``(N,)`` bool, which rows of the session were withheld.
        sent_ns: ``(N,)`` host time (``time.time_ns``) each row was sent at; 0 for rows not sent
            (withheld, or after a stop): what end-to-end latencies are measured from.
    """

    sent: int
    dropped: int
    audio_sent: int
    seconds: float
    dropped_mask: np.ndarray
    sent_ns: np.ndarray


def resolve_udp(host: str, port: int) -> tuple[int, tuple]:
    """Resolve ``host:port`` to a socket family and address; :class:`UserError` if it cannot be."""
    try:
        family, _, _, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
    except (socket.gaierror, UnicodeError) as error:
        raise UserError(f"cannot resolve host {host!r}: {error}") from None
    return family, address


def stream_session(
    session: StreamableSession,
    to: tuple[str, int],
    *,
    speed: float = 1.0,
    loss: float = 0.0,
    seed: int | None = None,
    audio_to: tuple[str, int] | None = None,
    audio: np.ndarray | None = None,
    progress: bool = False,
    stop: threading.Event | None = None,
    sock: socket.socket | None = None,
) -> StreamReport:
    """Send a session's datagrams in real time (``speed`` times faster) to ``to`` = (host, port).

    Args:
        session: the datagram fields and their send times.
        to: destination of the IMU datagrams.
        speed: play this many times faster than real time.
        loss: probability that each IMU datagram is withheld (independently).
        seed: seed of the loss draw.
        audio_to: destination of the audio stream, or ``None`` for no audio.
        audio: int16 samples at 44 kHz to stream there, from the stream's start (default: room noise
            as long as the session, :func:`watchdemo.sim.speech.speech_track` with nothing said).
        progress: show a progress bar on standard error.
        stop: set it to end the stream early.
        sock: a UDP socket to send from, kept open by the caller, so that several calls reach the
            recorder from one source, as the app's one socket does (default: a new one per call,
            which a recorder paired with an earlier call rejects).
    """
    if speed <= 0:
        raise UserError(f"speed must be positive, got {speed}")
    if not 0.0 <= loss < 1.0:
        raise UserError(f"loss must be a probability in [0, 1), got {loss}")
    from tqdm import tqdm

    datagrams = np.asarray(session.fields, dtype=np.float32).astype(protocol.IMU_WIRE_DTYPE)
    imu_times = np.asarray(session.send_time_s, dtype=float) / speed
    dropped = np.random.default_rng(seed).random(len(datagrams)) < loss
    family, imu_address = resolve_udp(*to)
    audio_datagrams: list[bytes] = []
    if audio_to is not None:
        _, audio_address = resolve_udp(*audio_to)
        audio_datagrams = _audio_datagrams(session, audio)
    period = protocol.AUDIO_SAMPLES_PER_DATAGRAM / protocol.AUDIO_SAMPLE_RATE_HZ / speed
    audio_times = np.arange(len(audio_datagrams)) * period
    # One schedule of both streams: indices below len(imu_times) are IMU datagrams, the rest audio.
    times = np.concatenate([imu_times, audio_times])
    order = np.argsort(times, kind="stable")
    is_audio = order >= len(imu_times)
    sent = audio_sent = 0
    sent_ns = np.zeros(len(datagrams), dtype=np.int64)
    own = sock is None
    sock = socket.socket(family, socket.SOCK_DGRAM) if own else sock
    with contextlib.closing(sock) if own else contextlib.nullcontext(sock), tqdm(
        total=len(datagrams), unit="datagram", disable=not progress, mininterval=0.5
    ) as bar:
        start = time.perf_counter()
        for position, index in enumerate(order):
            if stop is not None and stop.is_set():
                break
            delay = start + times[index] - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            if is_audio[position]:
                sock.sendto(audio_datagrams[index - len(imu_times)], audio_address)
                audio_sent += 1
                continue
            if not dropped[index]:
                sent_ns[index] = time.time_ns()
                sock.sendto(datagrams[index].tobytes(), imu_address)
                sent += 1
            bar.update(1)
        seconds = time.perf_counter() - start
    return StreamReport(sent=sent, dropped=int(dropped.sum()), audio_sent=audio_sent, seconds=seconds, dropped_mask=dropped,
                        sent_ns=sent_ns)


def _audio_datagrams(session: StreamableSession, audio: np.ndarray | None) -> list[bytes]:
    """The audio track cut into the app's 2048-byte datagrams (the last one padded with silence)."""
    if audio is None:
        from watchdemo.sim.speech import speech_track

        seconds = float(session.send_time_s[-1]) if len(session.send_time_s) else 0.0
        audio = speech_track([], seconds)
    per = protocol.AUDIO_SAMPLES_PER_DATAGRAM
    samples = np.asarray(audio, dtype=np.int16)
    padded = np.concatenate([samples, np.zeros(-len(samples) % per, dtype=np.int16)])
    return [protocol.encode_audio(chunk) for chunk in padded.reshape(-1, per)]
