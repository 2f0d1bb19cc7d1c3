"""Receive the watch's UDP streams and write them to a session MCAP file, with a live status.

One thread, one ``selectors`` loop over the IMU socket (and the audio socket when asked). A
datagram from a sender other than the paired watch is rejected unread (:mod:`watchdemo.record.pairing`);
every other one is validated (:func:`watchdemo.record.protocol.validate_imu`): good ones are written
verbatim to ``/watch/imu_raw`` and decoded to ``/watch/imu``; bad ones are counted by reason and
never written. Every ``flush_interval_s`` the counters go to ``/watch/status`` and the file is
flushed, which bounds what a SIGKILL can lose (see :mod:`watchdemo.record.session_io`).

A file that can no longer be written (the disk is full) stops the recorder with a
:class:`UserError`: the file is closed as it stands and keeps what was flushed, as after a kill.
"""

from __future__ import annotations

import collections
import dataclasses
import datetime
import errno
import os
import selectors
import socket
import sys
import threading
import time
from typing import Any, Callable, Iterator, Mapping, Sequence, TextIO

from watchdemo import __version__
from watchdemo.core.errors import UserError
from watchdemo.record import protocol
from watchdemo.record import session_io as sio
from watchdemo.record.pairing import REJECT_FOREIGN_SOURCE, Allowed, Pairing, Source

#: Socket receive buffer asked of the kernel, so bursts survive a flush (the kernel may cap it).
RECEIVE_BUFFER_BYTES = 4 * 1024 * 1024
_MAX_DATAGRAM = 65536


@dataclasses.dataclass(frozen=True)
class RecorderStatus:
    """A snapshot of the recorder's counters.

    Attributes:
        elapsed_s: seconds since the recorder started.
        rate_hz: accepted IMU datagrams per second over the last two seconds.
        accepted: IMU datagrams written.
        rejected: rejected datagrams by reason (see ``protocol.IMU_REJECT_REASONS``, ``audio_size``,
            ``foreign_source``).
        clock_backwards: accepted samples whose watch clock was earlier than the previous one's.
        audio_datagrams: audio datagrams written.
        calibrated: whether the latest sample carried a calibration.
        paired: the ``HOST:PORT`` each stream (``imu``, ``audio``) is paired with, once it is.
    """

    elapsed_s: float
    rate_hz: float
    accepted: int
    rejected: dict[str, int]
    clock_backwards: int
    audio_datagrams: int
    calibrated: bool
    paired: dict[str, str] = dataclasses.field(default_factory=dict)

    def counters(self) -> dict[str, Any]:
        """The counters as stored in ``/watch/status`` and the session metadata."""
        return {
            "accepted": self.accepted,
            "rejected": dict(self.rejected),
            "clock_backwards": self.clock_backwards,
            "audio_datagrams": self.audio_datagrams,
            "calibrated": self.calibrated,
            "paired": dict(self.paired),
        }

    def line(self) -> str:
        """One human-readable status line."""
        rejected = sum(self.rejected.values())
        reasons = ", ".join(f"{k} {v}" for k, v in self.rejected.items() if v)
        parts = [
            f"{self.elapsed_s:7.1f} s",
            f"{self.rate_hz:5.1f} Hz" + (f" from {self.paired['imu']}" if "imu" in self.paired else ""),
            f"accepted {self.accepted}",
            f"rejected {rejected}" + (f" ({reasons})" if reasons else ""),
            "calibrated" if self.calibrated else "not calibrated",
        ]
        if self.clock_backwards:
            parts.append(f"clock backwards {self.clock_backwards}")
        if self.audio_datagrams:
            parts.append(f"audio {self.audio_datagrams}")
        return "  ".join(parts)


class Recorder:
    """Listen for the watch's datagrams and write them to ``out``.

    The sockets are bound and the file is created on construction, so errors (port in use, path
    not writable) surface at once as :class:`UserError`; the ports are then ready to receive.

    Args:
        out: the session file to write.
        metadata: the ``session`` metadata known up front (subject, placement, app version, ...).
        host: address to listen on.
        port: IMU port (0 picks a free one; see :attr:`imu_address`).
        audio_port: audio port, or ``None`` to not listen for audio.
        flush_interval_s: how often counters are written and the file flushed.
        allow: the only sources to take datagrams from; empty (the default): pair with the first
            source that sends a valid datagram (see :mod:`watchdemo.record.pairing`).
    """

    def __init__(
        self,
        out: str | os.PathLike,
        metadata: Mapping[str, Any] | None = None,
        *,
        host: str = "0.0.0.0",
        port: int = protocol.IMU_PORT,
        audio_port: int | None = None,
        flush_interval_s: float = 0.5,
        allow: Sequence[Allowed] = (),
    ):
        self._selector = selectors.DefaultSelector()
        self._imu_socket = _bind_udp(host, port, "IMU")
        self._selector.register(self._imu_socket, selectors.EVENT_READ, self._on_imu)
        self.imu_address: tuple[str, int] = self._imu_socket.getsockname()[:2]
        """The (host, port) the IMU socket is bound to."""
        self._audio_socket = None
        self.audio_address: tuple[str, int] | None = None
        """The (host, port) the audio socket is bound to, or ``None``."""
        if audio_port is not None:
            try:
                self._audio_socket = _bind_udp(host, audio_port, "audio")
            except UserError:
                self._close_sockets()
                raise
            self._selector.register(self._audio_socket, selectors.EVENT_READ, self._on_audio)
            self.audio_address = self._audio_socket.getsockname()[:2]
        self.flush_interval_s = flush_interval_s
        started = {
            "recorder": f"watchdemo {__version__}",
            "started_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "imu_port": self.imu_address[1],
            "audio_port": None if self.audio_address is None else self.audio_address[1],
            "allow": [str(allowed) for allowed in allow] or None,
        }
        try:
            self._writer = sio.SessionWriter(out, {**(metadata or {}), **started})
        except OSError as error:
            self._close_sockets()
            raise UserError(f"cannot write {out}: {error.strerror or error}") from None
        self._closed = False
        self._pairing = Pairing(allow)
        self._start = time.monotonic()
        self._accepted = 0
        self._rejected = dict.fromkeys(
            (*protocol.IMU_REJECT_REASONS, protocol.REJECT_AUDIO_SIZE, REJECT_FOREIGN_SOURCE), 0
        )
        self._clock_backwards = 0
        self._audio_datagrams = 0
        self._calibrated = False
        self._last_clock_s: float | None = None
        self._rate_window: collections.deque[tuple[float, int]] = collections.deque([(self._start, 0)])

    @property
    def path(self) -> os.PathLike:
        """The session file being written."""
        return self._writer.path

    def status(self) -> RecorderStatus:
        """The current counters."""
        now = time.monotonic()
        then, accepted_then = self._rate_window[0]
        rate = (self._accepted - accepted_then) / (now - then) if now > then else 0.0
        return RecorderStatus(
            elapsed_s=now - self._start,
            rate_hz=rate,
            accepted=self._accepted,
            rejected=dict(self._rejected),
            clock_backwards=self._clock_backwards,
            audio_datagrams=self._audio_datagrams,
            calibrated=self._calibrated,
            paired=self._pairing.paired(),
        )

    def run(
        self,
        duration_s: float | None = None,
        stop: threading.Event | None = None,
        on_status: Callable[[RecorderStatus], None] | None = None,
    ) -> RecorderStatus:
        """Record until ``duration_s`` has passed or ``stop`` is set, then close the file.

        ``on_status`` is called with a fresh :class:`RecorderStatus` at every flush. Returns the
        final status.

        Raises:
            UserError: the session file could not be written (disk full): recording stopped, and
                the file keeps what was flushed before.
        """
        deadline = None if duration_s is None else self._start + duration_s
        next_flush = time.monotonic() + self.flush_interval_s
        try:
            while not (stop is not None and stop.is_set()):
                now = time.monotonic()
                if deadline is not None and now >= deadline:
                    break
                wake = next_flush if deadline is None else min(next_flush, deadline)
                for key, _ in self._selector.select(timeout=max(0.0, min(wake - now, 0.1))):
                    key.data(key.fileobj)
                if time.monotonic() >= next_flush:
                    next_flush += self.flush_interval_s
                    status = self._checkpoint()
                    if on_status is not None:
                        on_status(status)
        except OSError as error:  # the loop's only writes are the session file's
            raise self._write_failed(error) from None
        finally:
            status = self.close()
        return status

    def close(self) -> RecorderStatus:
        """Write the final counters and metadata, close the file and the sockets. Idempotent.

        Raises:
            UserError: the final records could not be written (disk full); the file keeps what was
                flushed before.
        """
        status = self.status()
        if not self._closed:
            self._closed = True
            try:
                self._write_status(status)
                ended = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
                self._writer.update_metadata({**status.counters(), "ended_utc": ended})
                self._writer.close()
            except OSError as error:
                raise self._write_failed(error) from None
            finally:
                self._close_sockets()
        return status

    def _write_failed(self, error: OSError) -> UserError:
        """Close the file as it stands (no more writes: what was flushed stays readable) and say so in one line."""
        self._closed = True
        self._writer.abandon()
        self._close_sockets()
        return UserError(
            f"stopped recording after {self._accepted} datagrams: cannot write {self.path}: {error.strerror or error}; "
            f"it keeps what was written up to the last flush ('watchdemo inspect {self.path}' reads it)"
        )

    def _close_sockets(self) -> None:
        self._selector.close()  # idempotent, as closing a socket is
        for sock in (self._imu_socket, self._audio_socket):
            if sock is not None:
                sock.close()

    def _checkpoint(self) -> RecorderStatus:
        """Write the counters to ``/watch/status`` and flush the file."""
        now = time.monotonic()
        self._rate_window.append((now, self._accepted))
        while len(self._rate_window) > 2 and now - self._rate_window[1][0] >= 2.0:
            self._rate_window.popleft()
        status = self.status()
        self._write_status(status)
        self._writer.flush()
        return status

    def _write_status(self, status: RecorderStatus) -> None:
        counters = status.counters()
        self._writer.write_json(sio.TOPIC_STATUS, sio.STATUS_SCHEMA_NAME, sio.STATUS_SCHEMA, time.time_ns(), counters)

    def _on_imu(self, sock: socket.socket) -> None:
        for datagram, source in _drain(sock):
            receive_ns = time.time_ns()
            if not self._pairing.admits("imu", source):
                self._rejected[REJECT_FOREIGN_SOURCE] += 1
                continue
            sample, reason = protocol.validate_imu(datagram)
            if reason is not None:
                self._rejected[reason] += 1
                continue
            self._pairing.pair("imu", source)
            self._writer.write_imu(receive_ns, datagram, sample)
            self._accepted += 1
            clock_s = protocol.watch_clock_s(sample)
            if self._last_clock_s is not None and protocol.clock_went_backwards(self._last_clock_s, clock_s):
                self._clock_backwards += 1
            self._last_clock_s = clock_s
            self._calibrated = protocol.is_calibrated(sample)

    def _on_audio(self, sock: socket.socket) -> None:
        for datagram, source in _drain(sock):
            receive_ns = time.time_ns()
            if not self._pairing.admits("audio", source):
                self._rejected[REJECT_FOREIGN_SOURCE] += 1
                continue
            if len(datagram) != protocol.AUDIO_DATAGRAM_SIZE:
                self._rejected[protocol.REJECT_AUDIO_SIZE] += 1
                continue
            self._pairing.pair("audio", source)
            self._writer.write_raw(sio.TOPIC_AUDIO_RAW, receive_ns, datagram, sio.AUDIO_RAW_ENCODING)
            self._audio_datagrams += 1


class StatusPrinter:
    """Print recorder status lines: in place on a terminal, every few seconds otherwise.

    Args:
        stream: where to print (standard error by default).
        every_s: seconds between lines when ``stream`` is not a terminal.
    """

    def __init__(self, stream: TextIO | None = None, every_s: float = 5.0):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.every_s = 0.0 if self.tty else every_s
        self._last = -float("inf")

    def __call__(self, status: RecorderStatus) -> None:
        if status.elapsed_s - self._last < self.every_s:
            return
        self._last = status.elapsed_s
        if self.tty:
            self.stream.write("\r\x1b[K" + status.line())
        else:
            self.stream.write(status.line() + "\n")
        self.stream.flush()

    def finish(self) -> None:
        """End the in-place line on a terminal."""
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _bind_udp(host: str, port: int, what: str) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
        sock.bind((host, port))
    except OSError as error:
        sock.close()
        if error.errno == errno.EADDRINUSE:
            raise UserError(
                f"{what} port {port} on {host} is already in use; stop the other program or choose another port"
            ) from None
        raise UserError(f"cannot listen for {what} on {host}:{port}: {error.strerror or error}") from None
    sock.setblocking(False)
    return sock


def _drain(sock: socket.socket) -> Iterator[tuple[bytes, Source]]:
    """Every datagram waiting on a non-blocking socket, with its sender."""
    while True:
        try:
            yield sock.recvfrom(_MAX_DATAGRAM)
        except (BlockingIOError, InterruptedError):
            return

