"""Damaged session files: every intact chunk comes back byte for byte, and what was lost is reported.

The recording is a virtual session written as ``watchdemo record`` writes (a status message and a
flush, so a chunk, every half second). What each chunk holds is read with the ``mcap`` package's
own reader from the undamaged file, independently of :func:`read_session`.
"""

from __future__ import annotations

import dataclasses
import io
import json
from pathlib import Path

import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk

from watchdemo.cli import main
from watchdemo.record import protocol
from watchdemo.record import session_io as sio
from watchdemo.sim.virtual_session import make_session

T0 = 1_700_000_000_000_000_000  # ns
FLUSH_S = 0.5  # the recorder's flush interval
# Where in a chunk record a flipped byte makes the chunk unreadable: the opcode, its length (low
# and high byte), uncompressed size, CRC, compression name length and name, records length, and
# the compressed records (first byte; the middle and last are added per chunk).
UNREADABLE_AT = (0, 1, 8, 25, 33, 37, 41, 45, 53)
# Where it does not: the message start and end times, which the CRC does not cover and the reader
# does not use (it takes a chunk's times from its messages).
HARMLESS_AT = (9, 17)


@dataclasses.dataclass(frozen=True)
class ChunkTruth:
    """One chunk of the undamaged file: where its record lies and what it holds."""

    offset: int
    length: int
    messages: list[tuple]

    @property
    def times(self) -> list[int]:
        return [message[1] for message in self.messages]


@dataclasses.dataclass(frozen=True)
class Recording:
    path: Path
    data: bytes
    chunks: list[ChunkTruth]
    metadata_at: list[tuple[int, int]]  # offset and length of each metadata record
    summary_start: int

    @property
    def messages(self) -> list[tuple]:
        return [message for chunk in self.chunks for message in chunk.messages]

    def without(self, *lost: int) -> list[tuple]:
        """Every message but those of the chunks numbered ``lost``."""
        return [message for i, chunk in enumerate(self.chunks) if i not in lost for message in chunk.messages]


def record_like_the_recorder(path: Path, seconds: float) -> None:
    """A virtual session as the recorder writes it: datagrams at their send times, counters and a flush each half second."""
    session = make_session(seconds=seconds, seed=1)
    writer = sio.SessionWriter(path, session.recording_metadata())

    def write_status(t_s: float, accepted: int) -> None:
        status = {"accepted": accepted, "rejected": {}, "clock_backwards": 0}
        writer.write_json(sio.TOPIC_STATUS, sio.STATUS_SCHEMA_NAME, sio.STATUS_SCHEMA, T0 + int(t_s * 1e9), status)

    next_flush_s = FLUSH_S
    for accepted, (t, row) in enumerate(zip(session.send_time_s, session.fields)):
        while t >= next_flush_s:
            write_status(next_flush_s, accepted)
            writer.flush()
            next_flush_s += FLUSH_S
        writer.write_imu(T0 + int(t * 1e9), protocol.encode_imu(row))
    write_status(next_flush_s, len(session.fields))  # as the recorder does on closing
    writer.update_metadata({"accepted": len(session.fields), "rejected": {}, "clock_backwards": 0})
    writer.close()


def read_truth(path: Path) -> Recording:
    """The chunks, metadata records and summary of an undamaged file, by the ``mcap`` package."""
    data = path.read_bytes()
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    chunks = []
    for index in summary.chunk_indexes:
        body = data[index.chunk_start_offset + 9 : index.chunk_start_offset + index.chunk_length]
        records = breakup_chunk(Chunk.read(ReadDataStream(io.BytesIO(body))), validate_crc=True)
        messages = [_as_tuple(record, summary) for record in records if isinstance(record, Message)]
        chunks.append(ChunkTruth(index.chunk_start_offset, index.chunk_length, messages))
    metadata_at = [(index.offset, index.length) for index in summary.metadata_indexes]
    summary_start = int.from_bytes(data[-37 + 9 : -37 + 17], "little")
    return Recording(path, data, chunks, metadata_at, summary_start)


def _as_tuple(message: Message, summary) -> tuple:
    channel = summary.channels[message.channel_id]
    schema = summary.schemas.get(channel.schema_id)
    return (channel.topic, message.log_time, bytes(message.data), channel.message_encoding, schema.name if schema else "")


def recovered(session: sio.SessionData) -> list[tuple]:
    return [(m.topic, m.log_time_ns, m.data, m.encoding, m.schema.name if m.schema else "") for m in session.messages]


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Recording:
    path = tmp_path_factory.mktemp("recovery") / "session.mcap"
    record_like_the_recorder(path, seconds=3.0)
    truth = read_truth(path)
    assert len(truth.chunks) >= 8 and recovered(sio.read_session(path, keep_messages=True)) == truth.messages
    return truth


def damaged(recording: Recording, path: Path, edit) -> sio.SessionData:
    """Read a copy of the recording to which ``edit`` (bytearray -> None or bytes) was done."""
    data = bytearray(recording.data)
    path.write_bytes(edit(data) or data)
    return sio.read_session(path, keep_messages=True)


def flip(at: int):
    def edit(data: bytearray) -> None:
        data[at] ^= 0xFF

    return edit


def assert_covers(lost_range: sio.Damage, chunk: ChunkTruth) -> None:
    """The reported range holds the chunk's messages, and its count is right (or close, if estimated)."""
    assert lost_range.start_ns <= min(chunk.times) and max(chunk.times) <= lost_range.end_ns
    assert lost_range.seconds <= FLUSH_S + 0.03
    if lost_range.exact:
        assert lost_range.messages == len(chunk.messages)
    else:
        assert lost_range.messages == pytest.approx(len(chunk.messages), rel=0.15, abs=3)


def test_a_flipped_byte_loses_only_its_chunk_and_says_so(recording, tmp_path):
    for k, chunk in enumerate(recording.chunks):
        for at in (*UNREADABLE_AT, chunk.length // 2, chunk.length - 1):
            session = damaged(recording, tmp_path / "flipped.mcap", flip(chunk.offset + at))
            assert recovered(session) == recording.without(k), (k, at)
            lost = session.lost
            assert lost.damaged and not lost.truncated and session.complete
            assert [part.held for part in lost.damage] == ["data"], (k, at)
            assert_covers(lost.damage[0], chunk)
            assert lost.exact == (at not in (1, 8))  # a broken length hides the chunk's message index
        for at in HARMLESS_AT:
            session = damaged(recording, tmp_path / "flipped.mcap", flip(chunk.offset + at))
            assert recovered(session) == recording.messages and session.lost == sio.Loss()


def test_5_kb_zeroed_in_the_middle_loses_only_the_chunks_it_touches(recording, tmp_path, capsys):
    start = len(recording.data) // 2 - 2560
    zeroed = range(start, start + 5120)

    def zero(data: bytearray) -> None:
        data[zeroed.start : zeroed.stop] = bytes(len(zeroed))

    session = damaged(recording, tmp_path / "zeroed.mcap", zero)
    touched = [i for i, c in enumerate(recording.chunks) if c.offset < zeroed.stop and zeroed.start < c.offset + c.length]
    assert recovered(session) == recording.without(*touched)
    lost = session.lost
    assert lost.damaged and not lost.truncated and lost.ranges
    for i in touched:
        assert any(r.start_ns <= min(recording.chunks[i].times) and max(recording.chunks[i].times) <= r.end_ns for r in lost.ranges)
    lost_messages = sum(len(recording.chunks[i].messages) for i in touched)
    assert lost.lost_messages == pytest.approx(lost_messages, rel=0.15)
    assert lost.lost_seconds == pytest.approx(len(touched) * FLUSH_S, abs=0.05)

    assert main(["inspect", str(session.path)]) == 0
    text = capsys.readouterr().out
    assert "damaged" in text.splitlines()[0] and "cut short" not in text
    assert f"lost         {lost.lost_seconds:.2f} s" in text
    assert main(["inspect", str(session.path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["damaged"] and not summary["truncated"] and summary["samples"] == len(session.fields)
    assert summary["lost_seconds"] == pytest.approx(lost.lost_seconds) and summary["lost_messages"] == lost.lost_messages
    first_sample = int(session.receive_time_ns[0])
    assert [r["start_s"] for r in summary["lost_ranges"]] == pytest.approx([(r.start_ns - first_sample) / 1e9 for r in lost.ranges])


def test_a_cut_in_a_chunk_is_cut_short_not_damaged(recording, tmp_path, capsys):
    k = len(recording.chunks) // 2
    cut = recording.chunks[k].offset + recording.chunks[k].length // 2
    session = damaged(recording, tmp_path / "cut.mcap", lambda data: bytes(data[:cut]))
    assert recovered(session) == [m for chunk in recording.chunks[:k] for m in chunk.messages]
    lost = session.lost
    assert lost.truncated and not lost.damaged and not session.complete
    assert [(part.held, part.cut) for part in lost.damage] == [("data", True)]
    assert_covers(lost.damage[0], recording.chunks[k])  # its time from the chunk's own header
    assert main(["inspect", str(session.path)]) == 0
    first_line = capsys.readouterr().out.splitlines()[0]
    assert "cut short" in first_line and "damaged" not in first_line


def test_damage_and_a_cut_in_one_file_are_both_reported(recording, tmp_path, capsys):
    chunk, last = recording.chunks[2], recording.chunks[-2]

    def flip_and_cut(data: bytearray) -> bytes:
        data[chunk.offset + chunk.length // 2] ^= 0xFF
        return bytes(data[: last.offset + 100])

    session = damaged(recording, tmp_path / "both.mcap", flip_and_cut)
    assert recovered(session) == [m for i, c in enumerate(recording.chunks[:-2]) if i != 2 for m in c.messages]
    assert session.lost.damaged and session.lost.truncated
    assert [(part.held, part.cut) for part in session.lost.damage] == [("data", False), ("data", True)]
    assert main(["inspect", str(session.path)]) == 0
    first_line = capsys.readouterr().out.splitlines()[0]
    assert "damaged" in first_line and "cut short" in first_line


@pytest.mark.parametrize("where", ["footer", "summary"])
def test_a_damaged_summary_loses_nothing(recording, tmp_path, where):
    at = len(recording.data) - 8 - 5 if where == "footer" else recording.summary_start + 20
    session = damaged(recording, tmp_path / "summary.mcap", flip(at))
    assert recovered(session) == recording.messages and session.complete
    assert session.metadata == sio.read_session(recording.path).metadata
    lost = session.lost
    assert lost.damaged and not lost.truncated and lost.lost_messages == 0 and lost.lost_seconds == 0
    assert [part.held for part in lost.damage] == ["summary"]


def test_without_the_summary_a_lost_channel_definition_is_counted_not_dropped(recording, tmp_path):
    """A cut file has no summary: damage to the chunk that defined the channels orphans their later messages."""
    first = recording.chunks[0]

    def flip_and_cut(data: bytearray) -> bytes:
        data[first.offset + first.length // 2] ^= 0xFF
        return bytes(data[: recording.chunks[-1].offset])

    session = damaged(recording, tmp_path / "orphans.mcap", flip_and_cut)
    orphans = sum(len(chunk.messages) for chunk in recording.chunks[1:-1])
    assert session.messages == [] and session.lost.unknown_channel_messages == orphans
    assert session.lost.lost_messages == orphans + len(first.messages)


def test_either_copy_of_the_metadata_serves(recording, tmp_path):
    whole = sio.read_session(recording.path).metadata
    (first_at, _), (final_at, _) = recording.metadata_at
    length_byte = 8  # the record's length, high byte: the record no longer frames
    first_lost = damaged(recording, tmp_path / "first.mcap", flip(first_at + length_byte))
    assert first_lost.metadata == whole and first_lost.complete
    assert [part.held for part in first_lost.lost.damage] == ["metadata"] and recovered(first_lost) == recording.messages

    final_lost = damaged(recording, tmp_path / "final.mcap", flip(final_at + length_byte))
    topic, _, last_status, *_ = recording.messages[-1]
    assert topic == sio.TOPIC_STATUS and final_lost.metadata["accepted"] == json.loads(last_status)["accepted"]
    assert not final_lost.complete
    assert final_lost.metadata["upper_arm_m"] == whole["upper_arm_m"] and final_lost.placement == sio.read_session(recording.path).placement
    assert [part.held for part in final_lost.lost.damage] == ["metadata"] and recovered(final_lost) == recording.messages


@pytest.mark.parametrize("at", [3, 8, 12])  # in the magic, the header's opcode, its profile
def test_a_damaged_header_loses_nothing(recording, tmp_path, at):
    session = damaged(recording, tmp_path / "header.mcap", flip(at))
    assert recovered(session) == recording.messages and session.complete
    assert [part.held for part in session.lost.damage] == ["header"] and session.lost.lost_messages == 0
