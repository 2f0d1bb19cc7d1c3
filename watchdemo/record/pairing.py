"""Which senders the recorder takes datagrams from: the paired watch, and nobody else.

UDP has no connections: any program that reaches the port can send datagrams that pass for the
watch's. So the recorder keeps to *sources*, a source being the (IPv4 address, UDP port) a
datagram came from:

- By default the first source that sends a *valid* datagram is paired for the session; from then
  on datagrams from any other source are rejected and counted as ``foreign_source``. Garbage
  pairs nothing: a datagram that fails validation is counted by its own reason and leaves the
  stream unpaired.
- With ``--allow ADDR[,ADDR]`` exactly the sources listed are taken, from the first datagram on:
  ``HOST`` admits any port of that host, ``HOST:PORT`` only that port.

Why the address *and* the port. The app sends each stream from one socket of its own (IMU from
port 46000 of the watch's address), so all of a stream's datagrams share one source. Pairing by
address alone would let in every other program on the watch's host, and on the recorder's own host
when the sender is local (the virtual watch, a second process on the same machine); pairing by
address and port lets in the app's one socket. The audio stream comes from another socket of the
same app, so each stream pairs its own port, and both must come from one host: the first valid
datagram of either stream pairs the host, and each stream then pairs the port its own first valid
datagram from that host came from. The price: if the app is restarted on a new port mid-session,
its datagrams count as ``foreign_source`` (the live status line shows them); record anew, or
allow the watch's whole host with ``--allow HOST``.
"""

from __future__ import annotations

import dataclasses
import socket
from typing import Sequence

#: A datagram's sender: IPv4 address and UDP port, as ``recvfrom`` gives it.
Source = tuple[str, int]

#: Reason a datagram is rejected when it comes from a source other than the paired (or allowed) ones.
REJECT_FOREIGN_SOURCE = "foreign_source"


@dataclasses.dataclass(frozen=True)
class Allowed:
    """A source ``--allow`` names: a host's IPv4 address, and a port (``None``: any port of it)."""

    host: str
    port: int | None = None

    def admits(self, source: Source) -> bool:
        return source[0] == self.host and self.port in (None, source[1])

    def __str__(self) -> str:
        return self.host if self.port is None else f"{self.host}:{self.port}"


def parse_allow(text: str) -> tuple[Allowed, ...]:
    """``ADDR[,ADDR...]``, each ``HOST`` or ``HOST:PORT``, host names resolved to IPv4 addresses.

    Raises:
        ValueError: an entry is empty, its port is not 1..65535, or its host does not resolve.
    """
    allowed = []
    for entry in (part.strip() for part in text.split(",")):
        host, colon, port = entry.rpartition(":") if ":" in entry else (entry, "", "")
        if not host or (colon and not (port.isdigit() and 0 < int(port) <= 65535)):
            raise ValueError(f"{entry!r} is not HOST or HOST:PORT (e.g. 192.168.1.23 or 192.168.1.23:46000)")
        try:
            address = socket.getaddrinfo(host, None, socket.AF_INET, socket.SOCK_DGRAM)[0][4][0]
        except (socket.gaierror, UnicodeError) as error:
            raise ValueError(f"cannot resolve {host!r} to an IPv4 address: {error}") from None
        allowed.append(Allowed(address, int(port) if colon else None))
    return tuple(allowed)


class Pairing:
    """The sources a recording takes, stream by stream (``"imu"``, ``"audio"``); see the module docstring.

    Args:
        allow: the sources to take; empty to pair with the first valid sender.
    """

    def __init__(self, allow: Sequence[Allowed] = ()) -> None:
        self.allow = tuple(allow)
        self._paired: dict[str, Source] = {}

    def admits(self, stream: str, source: Source) -> bool:
        """Whether a datagram of ``stream`` from ``source`` is to be validated and kept, or rejected unread."""
        if self.allow:
            return any(allowed.admits(source) for allowed in self.allow)
        paired = self._paired.get(stream)
        if paired is not None:
            return source == paired
        return not self._paired or source[0] == next(iter(self._paired.values()))[0]

    def pair(self, stream: str, source: Source) -> None:
        """Note that ``source`` sent a valid datagram of ``stream``: the first one to do so is its pair."""
        self._paired.setdefault(stream, source)

    def paired(self) -> dict[str, str]:
        """The source of each stream's first valid datagram, as ``HOST:PORT``, for the session metadata."""
        return {stream: f"{host}:{port}" for stream, (host, port) in self._paired.items()}
