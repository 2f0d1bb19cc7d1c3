"""Sessions on disk: the MCAP channels, schemas and metadata of a recording, written and read back.

A session file holds (see ``docs/frames-and-files.md``):

- ``/watch/imu_raw``: each accepted IMU datagram's 112 bytes, verbatim; log time = host receive time.
- ``/watch/imu``: the same sample decoded, JSON with a JSON Schema, for Foxglove and other viewers.
- ``/watch/audio_raw``: audio datagrams verbatim, when the audio stream was on.
- ``/watch/status``: the recorder's running counters (accepted, rejected by reason, ...), JSON.
- ``/demo/events``: demo markers, JSON ``{"t_ns", "kind", "goal"}``.
- Metadata records named ``session``: string to string, each value JSON-encoded.

Crash safety. The writer is flushed by its user (the recorder does so every half second), and each
flush closes an MCAP chunk, so a file cut short by SIGKILL still holds every chunk but the last.
The ``session`` metadata is written at the start (subject, placement) and again on
:meth:`SessionWriter.close` with the final counts; a reader applies, in file order, each
``session`` record and each ``/watch/status`` message over the previous ones, so a killed
recording keeps the counts of its last status message. ``metadata["complete"]`` is true only in
files that were closed normally.

Damage. :func:`read_session` reads the file itself, record by record, and skips what is
unreadable: a chunk whose CRC fails (or whose length, compression or framing is broken) is
skipped and reading goes on at the next intact record, found by scanning forward. Chunks carry
a CRC of their contents and stand alone, so every other chunk comes back as written; the
channels come from the summary at the end (CRC-checked) as well as from the chunks, so damage
to the chunk that defined a channel does not orphan the later messages of that channel. What
could not be read is reported as a :class:`Loss`: a cut end (truncation) apart from damaged
bytes, and for each unreadable chunk the log times it lay between and how many messages it
held (exact where its message index survived, else estimated). MCAP does not checksum records
outside chunks: damage to a metadata record is found where it breaks the record's framing
(the other copy of the metadata then serves), not where it only changes a value.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import re
import struct
import zlib
from pathlib import Path
from typing import Any, BinaryIO, Iterable, Iterator, Mapping

import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import (
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import CompressionType, Writer

from watchdemo import __version__
from watchdemo.core.errors import UserError
from watchdemo.core.placement import DEFAULT_PLACEMENT, Placement
from watchdemo.record import protocol

TOPIC_IMU_RAW = "/watch/imu_raw"
TOPIC_IMU = "/watch/imu"
TOPIC_AUDIO_RAW = "/watch/audio_raw"
TOPIC_STATUS = "/watch/status"
TOPIC_EVENTS = "/demo/events"
#: Name of the metadata records that describe the session.
SESSION_METADATA = "session"

#: Message encodings of the verbatim channels (custom names: no well-known MCAP encoding fits).
IMU_RAW_ENCODING = "watch-imu-f32be-x28"
AUDIO_RAW_ENCODING = "pcm-s16le-mono-44000"

IMU_SCHEMA_NAME = "watchdemo.WatchImu"
IMU_SCHEMA: dict[str, Any] = {
    "title": IMU_SCHEMA_NAME,
    "description": "One IMU datagram of the watch app, decoded; see docs/watch-protocol.md.",
    "type": "object",
    "properties": {name: {"type": "number", "description": doc} for name, doc in protocol.IMU_FIELD_DOCS},
    "required": list(protocol.IMU_FIELDS),
}
EVENT_SCHEMA_NAME = "watchdemo.DemoEvent"
EVENT_SCHEMA: dict[str, Any] = {
    "title": EVENT_SCHEMA_NAME,
    "description": "A demonstration marker.",
    "type": "object",
    "properties": {
        "t_ns": {"type": "integer", "description": "host time of the event, ns (as log times)"},
        "kind": {"type": "string", "enum": ["start", "stop", "discard"]},
        "goal": {
            "description": "the demo's goal in the env world frame, metres, where known",
            "type": ["array", "null"],
            "items": {"type": "number"},
        },
    },
    "required": ["t_ns", "kind"],
}
STATUS_SCHEMA_NAME = "watchdemo.RecorderStatus"
STATUS_SCHEMA: dict[str, Any] = {
    "title": STATUS_SCHEMA_NAME,
    "description": "The recorder's running counters; a reader applies the last one to the metadata.",
    "type": "object",
    "properties": {
        "accepted": {"type": "integer"},
        "rejected": {"type": "object", "additionalProperties": {"type": "integer"}},
        "clock_backwards": {"type": "integer"},
        "audio_datagrams": {"type": "integer"},
        "calibrated": {"type": "boolean"},
        "paired": {"type": "object", "additionalProperties": {"type": "string"},
                   "description": "HOST:PORT each stream (imu, audio) was paired with"},
    },
}


def encode_metadata(values: Mapping[str, Any]) -> dict[str, str]:
    """MCAP metadata is str -> str: JSON-encode every value."""
    return {str(key): json.dumps(value) for key, value in values.items()}


def decode_metadata(values: Mapping[str, str]) -> dict[str, Any]:
    """Inverse of :func:`encode_metadata`; values that are not JSON are kept as strings."""
    decoded = {}
    for key, text in values.items():
        try:
            decoded[key] = json.loads(text)
        except json.JSONDecodeError:
            decoded[key] = text
    return decoded


class SessionWriter:
    """Write a session MCAP file: JSON, raw and protobuf channels, and ``session`` metadata.

    The metadata given here is written at once; :meth:`update_metadata` adds to it, and
    :meth:`close` writes the merged whole again with ``complete: true``. Call :meth:`flush`
    regularly when the process might be killed: data since the last flush is what a kill loses.

    Args:
        path: the file to create (overwritten if it exists).
        metadata: the ``session`` metadata, JSON-able values.
        chunk_size: bytes after which a chunk is closed even without a flush.
    """

    def __init__(self, path: str | os.PathLike, metadata: Mapping[str, Any] | None = None, *, chunk_size: int = 256 * 1024):
        self.path = Path(path)
        self._file: BinaryIO = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"watchdemo {__version__}")
        self._channels: dict[str, int] = {}
        self._metadata: dict[str, Any] = dict(metadata or {})
        self._metadata["complete"] = False
        self._writer.add_metadata(SESSION_METADATA, encode_metadata(self._metadata))
        self._closed = False
        self.flush()

    @property
    def metadata(self) -> dict[str, Any]:
        """A copy of the metadata as it will be written on :meth:`close`."""
        return dict(self._metadata)

    def update_metadata(self, values: Mapping[str, Any]) -> None:
        """Merge ``values`` into the metadata written on :meth:`close`."""
        self._metadata.update(values)

    def write_raw(
        self,
        topic: str,
        log_time_ns: int,
        data: bytes,
        encoding: str,
        *,
        schema_name: str = "",
        schema_encoding: str = "",
        schema_data: bytes = b"",
    ) -> None:
        """Append one message of any encoding; the channel (and schema, if given) is created on first use."""
        channel_id = self._channels.get(topic)
        if channel_id is None:
            channel_id = self._register(topic, encoding, schema_name, schema_encoding, schema_data)
        self._writer.add_message(channel_id, log_time=log_time_ns, data=data, publish_time=log_time_ns)

    def write_json(self, topic: str, schema_name: str, schema: Mapping[str, Any], log_time_ns: int, obj: Any) -> None:
        """Append a JSON message whose channel carries ``schema`` (a JSON Schema)."""
        channel_id = self._channels.get(topic)
        if channel_id is None:
            channel_id = self._register(topic, "json", schema_name, "jsonschema", json.dumps(schema).encode())
        data = json.dumps(obj).encode()
        self._writer.add_message(channel_id, log_time=log_time_ns, data=data, publish_time=log_time_ns)

    def write_protobuf(self, topic: str, log_time_ns: int, message: Any) -> None:
        """Append a protobuf message (e.g. a Foxglove ``SceneUpdate``) with its descriptor as schema."""
        channel_id = self._channels.get(topic)
        if channel_id is None:
            from mcap_protobuf.schema import build_file_descriptor_set

            descriptors = build_file_descriptor_set(type(message)).SerializeToString()
            channel_id = self._register(topic, "protobuf", message.DESCRIPTOR.full_name, "protobuf", descriptors)
        data = message.SerializeToString()
        self._writer.add_message(channel_id, log_time=log_time_ns, data=data, publish_time=log_time_ns)

    def _register(self, topic: str, encoding: str, schema_name: str, schema_encoding: str, schema_data: bytes) -> int:
        schema_id = self._writer.register_schema(schema_name, schema_encoding, schema_data) if schema_encoding else 0
        channel_id = self._writer.register_channel(topic, encoding, schema_id)
        self._channels[topic] = channel_id
        return channel_id

    def write_imu(self, log_time_ns: int, datagram: bytes, sample: protocol.ImuSample | None = None) -> None:
        """Append an accepted IMU datagram: verbatim to ``/watch/imu_raw``, decoded to ``/watch/imu``."""
        sample = protocol.decode_imu(datagram) if sample is None else sample
        self.write_raw(TOPIC_IMU_RAW, log_time_ns, datagram, IMU_RAW_ENCODING)
        self.write_json(TOPIC_IMU, IMU_SCHEMA_NAME, IMU_SCHEMA, log_time_ns, sample._asdict())

    def write_event(self, t_ns: int, kind: str, goal: Iterable[float] | None = None) -> None:
        """Append a ``/demo/events`` marker (``start``, ``stop`` or ``discard``)."""
        event = {"t_ns": int(t_ns), "kind": kind, "goal": None if goal is None else [float(v) for v in goal]}
        self.write_json(TOPIC_EVENTS, EVENT_SCHEMA_NAME, EVENT_SCHEMA, int(t_ns), event)

    def flush(self) -> None:
        """Close the current chunk and push everything to the operating system."""
        self._writer.flush()

    def close(self) -> None:
        """Write the final metadata and the MCAP summary, and close the file. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self.flush()  # the last chunk goes before the final metadata, so the metadata wins on reading
        self._metadata["complete"] = True
        self._writer.add_metadata(SESSION_METADATA, encode_metadata(self._metadata))
        self._writer.finish()
        self._file.close()

    def abandon(self) -> None:
        """Close the file as it stands, without the final metadata and summary: for when writing
        failed (a full disk). What was flushed before stays readable, as after a kill. Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._file.close()
        except OSError:  # the buffered tail cannot be written either; the descriptor is closed all the same
            pass

    def __enter__(self) -> SessionWriter:
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.close()


@dataclasses.dataclass(frozen=True)
class RecordedMessage:
    """One message of a session file, with its channel's encoding and schema."""

    topic: str
    log_time_ns: int
    data: bytes
    encoding: str
    schema: Schema | None


@dataclasses.dataclass(frozen=True)
class ChannelInfo:
    """What a channel holds: its message count, message encoding and schema name."""

    messages: int
    encoding: str
    schema: str


@dataclasses.dataclass(frozen=True)
class Damage:
    """One unreadable stretch of a session file, and what of the recording it held.

    Attributes:
        offset: where in the file the unreadable bytes start.
        length: how many bytes were skipped.
        held: what the bytes were: ``"data"`` (a chunk of messages, or bytes that may have been
            one), ``"header"``, ``"metadata"``, ``"index"`` (a chunk's message index) or
            ``"summary"`` (the summary and footer, which only repeat what the data holds). Only
            ``"data"`` loses messages.
        start_ns: ``"data"``: the log time the lost messages came after (the last message of the
            intact chunk before; where there is none, the chunk's own index or header, or an
            estimate from its size), else None.
        end_ns: the same for the time they came before.
        messages: messages lost: the count in the chunk's message index where that survived
            (``exact``), else estimated from the intact chunks' messages per byte (of the file, or
            of the uncompressed size the chunk's header gives).
        exact: whether ``messages`` is a count rather than an estimate.
        cut: the file ends inside these bytes (the recording was cut short) rather than damaged.
    """

    offset: int
    length: int
    held: str
    start_ns: int | None = None
    end_ns: int | None = None
    messages: int = 0
    exact: bool = True
    cut: bool = False

    @property
    def seconds(self) -> float:
        """How long a stretch of the recording was lost (0 where nothing or no time is known)."""
        return 0.0 if self.start_ns is None or self.end_ns is None else (self.end_ns - self.start_ns) / 1e9


@dataclasses.dataclass(frozen=True)
class Loss:
    """What reading a session file could not recover (see :func:`read_session`).

    Attributes:
        damage: every unreadable stretch, in file order.
        truncated: the file ends before its footer: the writer never finished it (a crash or a
            kill cut the recording short); what was never written is not counted.
        unknown_channel_messages: messages of intact chunks whose channel definition was lost
            (only where both the defining chunk and the summary are damaged).
    """

    damage: tuple[Damage, ...] = ()
    truncated: bool = False
    unknown_channel_messages: int = 0

    @property
    def damaged(self) -> bool:
        """Whether bytes before the end were unreadable (as opposed to only a cut end)."""
        return any(not part.cut for part in self.damage)

    @property
    def ranges(self) -> list[Damage]:
        """The stretches that held messages (``held == "data"``)."""
        return [part for part in self.damage if part.held == "data"]

    @property
    def lost_seconds(self) -> float:
        """Seconds of recording lost, summed over :attr:`ranges`."""
        return sum(part.seconds for part in self.ranges)

    @property
    def lost_messages(self) -> int:
        """Messages lost, of all channels (partly estimated unless :attr:`exact`)."""
        return sum(part.messages for part in self.damage) + self.unknown_channel_messages

    @property
    def exact(self) -> bool:
        """Whether :attr:`lost_messages` is a count rather than an estimate."""
        return all(part.exact for part in self.damage)


@dataclasses.dataclass
class SessionData:
    """A whole session read into memory (see :func:`read_session`).

    Attributes:
        path: the file it was read from.
        fields: ``(N, 28)`` float32, accepted IMU datagrams decoded, in receive order.
        receive_time_ns: ``(N,)`` int64 host receive times.
        metadata: the ``session`` metadata, with counters from the last status where the file was cut.
        placement: where the person stood in the env world (from the metadata).
        events: ``/demo/events`` markers, dicts with ``t_ns``, ``kind`` and ``goal``.
        audio: int16 samples of ``/watch/audio_raw`` (may be empty).
        audio_time_ns: ``(len(audio),)`` int64 host time of each sample: a datagram's receive time for
            its last sample, earlier samples spaced back at 44 kHz.
        channels: message count, encoding and schema of every channel.
        complete: whether the file was closed normally (False: cut short, read up to the cut, or its
            final metadata was damaged).
        messages: every message in file order, verbatim, when read with ``keep_messages=True``
            (for stages that copy the session: one pass over the file instead of two), else None.
        lost: what could not be read back: a cut end, damaged chunks and what they held.
    """

    path: Path
    fields: np.ndarray
    receive_time_ns: np.ndarray
    metadata: dict[str, Any]
    placement: Placement
    events: list[dict[str, Any]]
    audio: np.ndarray
    audio_time_ns: np.ndarray
    channels: dict[str, ChannelInfo]
    complete: bool
    messages: list[RecordedMessage] | None = None
    lost: Loss = Loss()


MCAP_MAGIC = b"\x89MCAP0\r\n"
_PREFIX = struct.Struct("<BQ")  # every record: opcode, length of the body
_CHUNK_HEAD = struct.Struct("<QQQII")  # message start and end time, uncompressed size and CRC, compression length
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_INDEX_HEAD = struct.Struct("<HI")  # message index: channel id, length of its (log time, offset) pairs
_FOOTER = struct.Struct("<BQQQI")  # opcode, length, summary start, summary offset start, summary CRC
#: Longest record accepted: a damaged length must not make the reader allocate gigabytes.
_MAX_RECORD = 1 << 30
#: Where a record may start: an MCAP opcode, then a length under 4 GiB (its high four bytes zero).
_RECORD_START = re.compile(rb"(?=[\x01-\x0f].{4}\x00{4})", re.DOTALL)
#: What a record's framing or contents being damaged raises while it is read.
_DAMAGE_ERRORS = (McapError, ValueError, struct.error, zstandard.ZstdError, EOFError)
#: Records outside chunks that SessionWriter files hold, read with the mcap package's own readers.
_PLAIN_RECORDS = {
    Opcode.HEADER: Header.read,
    Opcode.FOOTER: Footer.read,
    Opcode.SCHEMA: Schema.read,
    Opcode.CHANNEL: Channel.read,
    Opcode.CHUNK_INDEX: ChunkIndex.read,
    Opcode.ATTACHMENT_INDEX: AttachmentIndex.read,
    Opcode.STATISTICS: Statistics.read,
    Opcode.METADATA: Metadata.read,
    Opcode.METADATA_INDEX: MetadataIndex.read,
    Opcode.SUMMARY_OFFSET: SummaryOffset.read,
    Opcode.DATA_END: DataEnd.read,
}
#: What an unreadable stretch held, by the opcode it starts with (anything else may have been data).
_HELD_BY_OPCODE = {
    Opcode.HEADER: "header",
    Opcode.METADATA: "metadata",
    Opcode.MESSAGE_INDEX: "index",
    **dict.fromkeys(
        (Opcode.DATA_END, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.STATISTICS, Opcode.CHUNK_INDEX, Opcode.ATTACHMENT_INDEX,
         Opcode.METADATA_INDEX, Opcode.SUMMARY_OFFSET, Opcode.FOOTER),
        "summary",
    ),
}


class _StrictStream(ReadDataStream):
    """A record body's stream that fails when a length inside the record points past its end."""

    def read(self, length: int) -> bytes:
        data = super().read(length)
        if len(data) != length:
            raise EndOfFile()
        return data


@dataclasses.dataclass(frozen=True)
class _Chunk:
    """A chunk whose CRC checked out: its schemas, channels and messages ``(channel id, log time, data)``."""

    records: list[Any]
    messages: int
    first_ns: int  # log time of its first message in file order
    last_ns: int  # ... and of its last
    size: int  # uncompressed bytes


@dataclasses.dataclass(frozen=True)
class _Index:
    """A message index record: the log times of one channel's messages in the chunk before it."""

    times: np.ndarray


def _read_plain(read: Any, body: memoryview) -> Any:
    """A record read by the mcap package's ``read``, which must use up exactly its body."""
    stream = _StrictStream(io.BytesIO(body))
    record = read(stream)
    if stream.count != len(body):
        raise ValueError("record longer than its contents")
    return record


def _read_chunk(body: memoryview) -> _Chunk:
    """Decompress a chunk, check its CRC and split it into records; raises on any damage."""
    _, _, size, crc, name_length = _CHUNK_HEAD.unpack_from(body)
    at = _CHUNK_HEAD.size + name_length
    compression = str(body[_CHUNK_HEAD.size : at], "utf-8")
    (data_length,) = struct.unpack_from("<Q", body, at)
    if at + 8 + data_length != len(body):
        raise ValueError("chunk length does not match its record")
    data = _decompress(compression, body[at + 8 :], size)
    if len(data) != size or (crc and zlib.crc32(data) != crc):
        raise ValueError("chunk CRC mismatch")
    return _chunk_records(data)


def _decompress(compression: str, data: memoryview, size: int) -> bytes:
    """A chunk's records, uncompressed (SessionWriter writes zstd; uncompressed chunks are read too)."""
    if compression == "":
        return bytes(data)
    if compression != "zstd":
        raise ValueError(f"unsupported chunk compression {compression!r}")
    if size > _MAX_RECORD or zstandard.frame_content_size(data) not in (size, -1):
        raise ValueError("chunk size does not match its compressed frame")
    return zstandard.decompress(data, max_output_size=size)


def _chunk_records(data: bytes) -> _Chunk:
    """The records of an uncompressed chunk; messages stay tuples (a record object each is slow)."""
    records: list[Any] = []
    times: list[int] = []
    at = 0
    while at < len(data):
        opcode, length = _PREFIX.unpack_from(data, at)
        body, at = at + _PREFIX.size, at + _PREFIX.size + length
        if opcode == Opcode.MESSAGE:
            channel_id, _, log_time, _ = _MESSAGE_HEAD.unpack_from(data, body)
            records.append((channel_id, log_time, data[body + _MESSAGE_HEAD.size : at]))
            times.append(log_time)
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            records.append(_read_plain(_PLAIN_RECORDS[opcode], memoryview(data)[body:at]))
    if at != len(data):
        raise ValueError("chunk records overrun the chunk")
    return _Chunk(records, len(times), times[0] if times else 0, times[-1] if times else 0, len(data))


def _read_message_index(body: memoryview) -> _Index:
    """A message index record, checked for consistent lengths (it has no CRC)."""
    _, length = _INDEX_HEAD.unpack_from(body)
    if length % 16 or _INDEX_HEAD.size + length != len(body):
        raise ValueError("message index length does not match its record")
    return _Index(np.frombuffer(body, "<u8", offset=_INDEX_HEAD.size).reshape(-1, 2)[:, 0])


def _parse_record(buf: memoryview, pos: int) -> tuple[Any, int] | None:
    """The intact record at ``pos`` and the offset where it ends, or None where none starts there."""
    if pos + _PREFIX.size > len(buf):
        return None
    opcode, length = _PREFIX.unpack_from(buf, pos)
    end = pos + _PREFIX.size + length
    if length > _MAX_RECORD or end > len(buf):
        return None
    body = buf[pos + _PREFIX.size : end]
    try:
        if opcode == Opcode.CHUNK:
            return _read_chunk(body), end
        if opcode == Opcode.MESSAGE_INDEX:
            return _read_message_index(body), end
        if opcode in _PLAIN_RECORDS:
            return _read_plain(_PLAIN_RECORDS[opcode], body), end
    except _DAMAGE_ERRORS:
        pass
    return None


def _next_record(buf: memoryview, start: int) -> int:
    """Where the first intact record at or after ``start`` begins (the file's end if none does)."""
    for match in _RECORD_START.finditer(buf, start):
        if _parse_record(buf, match.start()) is not None:
            return match.start()
    return len(buf)


def _walk(buf: memoryview) -> Iterator[tuple[int, int, Any]]:
    """The records of an MCAP file's data section in order, as ``(offset, end, record)``.

    An unreadable stretch comes as ``(offset, end, None)``, and reading goes on at the next intact
    record after it. The walk ends at the data end record (the summary after it is read, with its
    CRC, by :func:`_read_summary`), at the footer, or at the end of the file.
    """
    pos = len(MCAP_MAGIC) if buf[: len(MCAP_MAGIC)] == MCAP_MAGIC else 0
    while pos < len(buf):
        parsed = _parse_record(buf, pos)
        if parsed is None:
            end = _next_record(buf, pos + 1)
            yield pos, end, None
            pos = end
            continue
        record, end = parsed
        yield pos, end, record
        if isinstance(record, (DataEnd, Footer)):
            return
        pos = end


def _read_summary(buf: memoryview) -> tuple[dict[int, Schema], dict[int, Channel]] | None:
    """The schemas and channels of the summary section, or None where the footer or its CRC fails."""
    footer_at = len(buf) - len(MCAP_MAGIC) - _FOOTER.size
    if footer_at < len(MCAP_MAGIC):
        return None
    opcode, length, start, _, crc = _FOOTER.unpack_from(buf, footer_at)
    start_plausible = start == 0 or len(MCAP_MAGIC) <= start <= footer_at
    if opcode != Opcode.FOOTER or length != _FOOTER.size - _PREFIX.size or not start_plausible:
        return None
    if start and crc and zlib.crc32(buf[start : footer_at + _FOOTER.size - 4]) != crc:
        return None
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    pos = start or footer_at
    while pos < footer_at:
        parsed = _parse_record(buf, pos)
        if parsed is None:
            return None
        record, pos = parsed
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
    return schemas, channels


@dataclasses.dataclass
class _Read:
    """An intact chunk as the ledger keeps it; ``end`` grows over the message index after it."""

    offset: int
    end: int
    first_ns: int
    last_ns: int
    messages: int
    size: int  # uncompressed bytes


@dataclasses.dataclass
class _Unreadable:
    """An unreadable stretch, with the message indexes that follow it (a lost chunk's own count)."""

    offset: int
    end: int
    index_times: list[np.ndarray] = dataclasses.field(default_factory=list)


@dataclasses.dataclass(frozen=True)
class _Rates:
    """What the intact chunks say about the recording, to estimate what a lost one held."""

    messages_per_byte: float  # per byte of the file (a chunk and its message index)
    messages_per_size: float  # per uncompressed byte
    ns_per_byte: float
    longest_ns: int
    largest_size: int

    @classmethod
    def of(cls, reads: list[_Read]) -> _Rates:
        if not reads:
            return cls(0.0, 0.0, 0.0, 0, 0)
        messages = sum(read.messages for read in reads)
        file_bytes = sum(read.end - read.offset for read in reads)
        return cls(
            messages_per_byte=messages / file_bytes,
            messages_per_size=messages / max(sum(read.size for read in reads), 1),
            ns_per_byte=sum(read.last_ns - read.first_ns for read in reads) / file_bytes,
            longest_ns=max(read.last_ns - read.first_ns for read in reads),
            largest_size=max(read.size for read in reads),
        )


class _Ledger:
    """Where one pass over a file found intact chunks and unreadable stretches; gives the :class:`Loss`."""

    def __init__(self, buf: memoryview, summary_intact: bool):
        self.buf = buf
        self.summary_intact = summary_intact
        self.entries: list[_Read | _Unreadable] = []
        self.read_any = False
        self.data_end: int | None = None
        self.footer = False
        self.unknown_channel_messages = 0

    def note(self, offset: int, end: int, record: Any) -> None:
        """Keep what the walk found at ``offset``."""
        if record is None:
            self.entries.append(_Unreadable(offset, end))
            return
        self.read_any = True
        if isinstance(record, _Chunk):
            self.entries.append(_Read(offset, end, record.first_ns, record.last_ns, record.messages, record.size))
        elif isinstance(record, _Index) and self.entries:
            last = self.entries[-1]
            if isinstance(last, _Read):
                last.end = end
            else:
                last.index_times.append(record.times)
        elif isinstance(record, DataEnd):
            self.data_end = end
        self.footer = self.footer or isinstance(record, Footer)

    @property
    def closed(self) -> bool:
        """Whether the writer finished the file: its footer (intact or found) or closing magic is there."""
        ends_with_magic = len(self.buf) > 2 * len(MCAP_MAGIC) and self.buf[-len(MCAP_MAGIC) :] == MCAP_MAGIC
        return self.summary_intact or self.footer or ends_with_magic

    def loss(self) -> Loss:
        """Everything unreadable, with what each stretch held."""
        rates = _Rates.of([entry for entry in self.entries if isinstance(entry, _Read)])
        damage = [self._damage(i, rates) for i, entry in enumerate(self.entries) if isinstance(entry, _Unreadable)]
        if self.data_end is not None and not self.summary_intact:
            damage.append(Damage(self.data_end, len(self.buf) - self.data_end, "summary", cut=not self.closed))
        return Loss(tuple(damage), not self.closed, self.unknown_channel_messages)

    def _damage(self, i: int, rates: _Rates) -> Damage:
        bad = self.entries[i]
        cut = bad.end == len(self.buf) and not self.closed
        held = self._held(bad)
        if held != "data":
            return Damage(bad.offset, bad.end - bad.offset, held, cut=cut)
        before = next((e for e in reversed(self.entries[:i]) if isinstance(e, _Read)), None)
        after = next((e for e in self.entries[i + 1 :] if isinstance(e, _Read)), None)
        header = self._chunk_header(bad, before, after, rates)
        start, end = self._span(bad, before, after, header, rates)
        counted = self._counted(bad)
        messages = counted if counted is not None else self._estimate(bad, header, rates)
        return Damage(bad.offset, bad.end - bad.offset, "data", start, end, messages, counted is not None, cut)

    def _held(self, bad: _Unreadable) -> str:
        if bad.offset <= len(MCAP_MAGIC):  # the magic, or the header record after it
            return "header"
        return _HELD_BY_OPCODE.get(self.buf[bad.offset], "data")

    def _counted(self, bad: _Unreadable) -> int | None:
        """The lost chunk's message count from its message index: where the stretch is exactly one
        record (its length intact) and the index after it survived."""
        if not bad.index_times or bad.offset + _PREFIX.size > len(self.buf):
            return None
        _, length = _PREFIX.unpack_from(self.buf, bad.offset)
        return sum(len(times) for times in bad.index_times) if bad.offset + _PREFIX.size + length == bad.end else None

    def _chunk_header(
        self, bad: _Unreadable, before: _Read | None, after: _Read | None, rates: _Rates
    ) -> tuple[int, int, int] | None:
        """Message start and end time and uncompressed size from the lost chunk's own header, where
        the stretch starts with one and its values are plausible (in order with the neighbours, no
        longer or larger than twice the intact chunks)."""
        if self.buf[bad.offset] != Opcode.CHUNK or bad.offset + _PREFIX.size + 24 > len(self.buf):
            return None
        start, end, size = struct.unpack_from("<QQQ", self.buf, bad.offset + _PREFIX.size)
        in_order = (before is None or before.last_ns <= start) and start <= end
        in_order = in_order and (after is None or end <= after.first_ns)
        usual = end - start <= 2 * rates.longest_ns and size <= 2 * rates.largest_size
        return (start, end, size) if in_order and usual else None

    def _span(
        self,
        bad: _Unreadable,
        before: _Read | None,
        after: _Read | None,
        header: tuple[int, int, int] | None,
        rates: _Rates,
    ) -> tuple[int | None, int | None]:
        """The log times the lost messages lay between: the neighbouring intact chunks' last and first
        message; where one is missing, the chunk's own index or header, else an estimate from its size."""
        own = self._indexed_times(bad) or header
        start = before.last_ns if before else own[0] if own else None
        end = after.first_ns if after else own[1] if own else None
        if start is None and end is None:
            return None, None
        guess = round((bad.end - bad.offset) * rates.ns_per_byte)
        start = end - guess if start is None else start
        end = start + guess if end is None else end
        return start, max(start, end)

    def _indexed_times(self, bad: _Unreadable) -> tuple[int, int] | None:
        """First and last log time of the lost chunk by its message index, where that counts it."""
        if not self._counted(bad):
            return None
        times = np.concatenate(bad.index_times)
        return int(times.min()), int(times.max())

    def _estimate(self, bad: _Unreadable, header: tuple[int, int, int] | None, rates: _Rates) -> int:
        """Messages in a lost stretch by the intact chunks' density: per byte of the stretch, or per
        uncompressed byte its chunk header gives, whichever is more (a cut chunk is shorter than
        its header says; a stretch over several chunks is longer than the first one's header)."""
        by_bytes = (bad.end - bad.offset) * rates.messages_per_byte
        by_header = header[2] * rates.messages_per_size if header else 0.0
        return round(max(by_bytes, by_header))


class _Scan:
    """One pass over a session file that reads every intact record and skips damaged ones.

    Iterating yields messages and metadata records in file order; afterwards :attr:`complete`
    says whether the file was closed normally and :attr:`loss` what could not be read.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.complete = False
        self.loss = Loss()
        if not self.path.is_file():
            raise UserError(f"{self.path}: no such file")

    def __iter__(self) -> Iterator[RecordedMessage | Metadata]:
        buf = memoryview(self.path.read_bytes())
        summary = _read_summary(buf)
        schemas, channels = summary or ({}, {})
        ledger = _Ledger(buf, summary is not None)
        for offset, end, record in _walk(buf):
            ledger.note(offset, end, record)
            if isinstance(record, _Chunk):
                yield from _chunk_messages(record, schemas, channels, ledger)
            elif isinstance(record, Metadata):
                yield record
        if not ledger.read_any:
            raise UserError(f"{self.path}: not an MCAP session file (empty, or not MCAP)")
        self.complete = ledger.closed
        self.loss = ledger.loss()


def _chunk_messages(
    chunk: _Chunk, schemas: dict[int, Schema], channels: dict[int, Channel], ledger: _Ledger
) -> Iterator[RecordedMessage]:
    """A chunk's messages, taking in the schemas and channels it defines; orphans are counted as lost."""
    for record in chunk.records:
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif record[0] in channels:
            channel = channels[record[0]]
            schema = schemas.get(channel.schema_id)
            yield RecordedMessage(channel.topic, record[1], record[2], channel.message_encoding, schema)
        else:
            ledger.unknown_channel_messages += 1


def iter_messages(path: str | os.PathLike, topics: Iterable[str] | None = None) -> Iterator[RecordedMessage]:
    """Yield the messages of a session file in file order, optionally only those of ``topics``."""
    wanted = None if topics is None else set(topics)
    for item in _Scan(path):
        if isinstance(item, RecordedMessage) and (wanted is None or item.topic in wanted):
            yield item


def read_session(path: str | os.PathLike, keep_messages: bool = False) -> SessionData:
    """Read a session file, finalised, cut short by a crash or damaged; raises :class:`UserError` if
    nothing in it is MCAP.

    Damaged chunks are skipped and reported in :attr:`SessionData.lost`. ``keep_messages`` also
    keeps every message verbatim (:attr:`SessionData.messages`).
    """
    scan = _Scan(path)
    messages: list[RecordedMessage] | None = [] if keep_messages else None
    metadata: dict[str, Any] = {}
    imu_raw: list[bytes] = []
    imu_times: list[int] = []
    audio_raw: list[bytes] = []
    audio_times: list[int] = []
    events: list[dict[str, Any]] = []
    counts: dict[str, list] = {}
    for item in scan:
        if isinstance(item, Metadata):
            if item.name == SESSION_METADATA:
                metadata.update(decode_metadata(item.metadata))
            continue
        if messages is not None:
            messages.append(item)
        schema_name = item.schema.name if item.schema else ""
        counts.setdefault(item.topic, [0, item.encoding, schema_name])[0] += 1
        if item.topic == TOPIC_IMU_RAW:
            imu_raw.append(item.data)
            imu_times.append(item.log_time_ns)
        elif item.topic == TOPIC_AUDIO_RAW:
            audio_raw.append(item.data)
            audio_times.append(item.log_time_ns)
        elif item.topic == TOPIC_STATUS:
            metadata.update(json.loads(item.data))
        elif item.topic == TOPIC_EVENTS:
            events.append(json.loads(item.data))
    metadata["complete"] = scan.complete and bool(metadata.get("complete", True))
    audio, audio_time_ns = _join_audio(audio_raw, audio_times)
    return SessionData(
        path=scan.path,
        fields=protocol.decode_imu_array(imu_raw) if imu_raw else np.zeros((0, len(protocol.IMU_FIELDS)), np.float32),
        receive_time_ns=np.array(imu_times, dtype=np.int64),
        metadata=metadata,
        placement=Placement.from_dict(metadata["placement"]) if "placement" in metadata else DEFAULT_PLACEMENT,
        events=events,
        audio=audio,
        audio_time_ns=audio_time_ns,
        channels={topic: ChannelInfo(*info) for topic, info in counts.items()},
        complete=metadata["complete"],
        messages=messages,
        lost=scan.loss,
    )


def _join_audio(datagrams: list[bytes], receive_ns: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate audio datagrams and give each sample a host time (see :class:`SessionData`)."""
    if not datagrams:
        return np.zeros(0, np.int16), np.zeros(0, np.int64)
    samples = [protocol.decode_audio(d) for d in datagrams]
    period_ns = 1e9 / protocol.AUDIO_SAMPLE_RATE_HZ
    times = [t - np.round(np.arange(len(s))[::-1] * period_ns).astype(np.int64) for s, t in zip(samples, receive_ns)]
    return np.concatenate(samples), np.concatenate(times)


def copy_session(src: str | os.PathLike, dst: str | os.PathLike, metadata: Mapping[str, Any] | None = None) -> SessionWriter:
    """Copy every channel of ``src`` into a new file ``dst`` and return its open writer.

    Later stages use this to add their own channels (``/pose/...``, ``/demo/events``) to a session
    without touching the original. ``metadata`` is merged over the source's; the caller closes
    the writer. ``dst`` must differ from ``src``.
    """
    if Path(src).resolve() == Path(dst).resolve():
        raise UserError(f"{dst}: the copy must go to a different file than its source")
    session = read_session(src, keep_messages=True)
    source = dict(session.metadata)
    source.pop("complete", None)
    writer = SessionWriter(dst, {**source, **(metadata or {})})
    copy_messages(session.messages, writer)
    return writer


def copy_messages(messages: Iterable[RecordedMessage], writer: SessionWriter, skip_prefix: str | None = None) -> None:
    """Write ``messages`` (verbatim, with their schemas) to ``writer``: those of
    :func:`iter_messages`, or a session's kept :attr:`SessionData.messages`.

    Topics starting with ``skip_prefix`` are left out, so a stage can replace its own channels.
    """
    for message in messages:
        if skip_prefix is not None and message.topic.startswith(skip_prefix):
            continue
        schema = message.schema
        writer.write_raw(
            message.topic,
            message.log_time_ns,
            message.data,
            message.encoding,
            schema_name=schema.name if schema else "",
            schema_encoding=schema.encoding if schema else "",
            schema_data=bytes(schema.data) if schema else b"",
        )

