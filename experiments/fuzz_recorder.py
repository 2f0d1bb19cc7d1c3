"""Fuzz ``watchdemo record`` over loopback UDP: a million mutated datagrams among 10^5 valid ones, per stream.

The recorder is the real ``watchdemo record`` in its own process (IMU and audio ports), as in
``bench_recorder.py``. This process is the watch (one socket per stream, as the app has) and two
intruders (a socket on 127.0.0.2, another host; one on another port of 127.0.0.1, another program).
For each stream it sends, in batches at full loopback speed, valid datagrams shuffled among
mutations of them: random bytes of random length 0-2048, bit flips of valid ones, NaN and the
infinities in every field (several NaN bit patterns), byte-swapped floats, cut and padded ones,
datagrams of the other stream, and valid ones from the intruders; then bursts far larger than the
socket buffer. Every datagram's fate is known beforehand: an oracle written here, apart from
``validate_imu``, says which are valid (a flipped bit often leaves a datagram valid: it must be kept).

How kernel drops are told from recorder drops. The kernel counts what it drops for each socket
(the ``drops`` column of ``/proc/net/udp``, read before and after every batch and burst), and a
socket's ``rx_queue`` there says what waits unread. After each batch the sender waits until both
queues are empty, so batches (where all valid datagrams go) never meet a full buffer; bursts, of
one kind of invalid datagram only, are sent without waiting, to make the kernel drop. The checks:

- the recorder process stays up and ends cleanly on SIGTERM, with a finalised file;
- the file holds exactly the valid datagrams of the watch's sockets, byte for byte and in order
  (SHA-256 of each stream), and each IMU datagram in it passes ``validate_imu``: none invalid;
- the kernel dropped nothing in the batches, so no valid datagram was lost to it;
- the recorder's counts add up: accepted, audio datagrams and every rejection reason equal the
  oracle's, burst datagrams less the kernel's drops of them counted under their one reason; and
  sent = accepted + rejected + kernel drops, exactly.

    .venv/bin/python experiments/fuzz_recorder.py                  # 10^6 + 10^5 per stream, ~ minutes
    .venv/bin/python experiments/fuzz_recorder.py --batches 10     # a quick look
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import hashlib
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Iterator

import numpy as np
from mcap.reader import make_reader

from watchdemo.record import protocol
from watchdemo.record.session_io import (
    TOPIC_AUDIO_RAW,
    TOPIC_IMU_RAW,
    TOPIC_STATUS,
    iter_messages,
)

RESULTS = Path(__file__).parent / "results" / "fuzz_recorder.json"
IMU, AUDIO = "imu", "audio"
#: Mutations per batch and stream, by kind (800 in all), and valid datagrams per batch and stream.
IMU_KINDS = {"random": 200, "bitflip": 200, "nonfinite": 150, "byteswap": 100, "resized": 70, "foreign": 80}
AUDIO_KINDS = {"random": 300, "imu_datagram": 100, "resized": 200, "bitflip": 60, "byteswap": 60, "foreign": 80}
VALID_PER_BATCH = 100
#: Bit patterns put into fields: quiet NaN, negative NaN, signalling NaN, NaN with a payload, +inf, -inf.
NONFINITE_BITS = np.array([0x7FC00000, 0xFFC00000, 0x7F800001, 0x7FFFFFFF, 0x7F800000, 0xFF800000], dtype=np.uint32)
#: The one kind of datagram each stream's bursts are made of, and the reason it is rejected for.
BURST = {IMU: (protocol.AUDIO_DATAGRAM_SIZE, protocol.REJECT_SIZE), AUDIO: (1000, protocol.REJECT_AUDIO_SIZE)}
FOREIGN_SOURCE = "foreign_source"
WATCH_HOST, OTHER_HOST = "127.0.0.1", "127.0.0.2"


# ------------------------------------------------------------------------------------ datagrams


def valid_rows(rng: np.random.Generator, n: int, first: int) -> np.ndarray:
    """``n`` valid IMU rows, numbered ``first`` on in ``nano`` so that every one is distinct."""
    rows = rng.normal(size=(n, len(protocol.IMU_FIELDS))).astype(np.float32)
    rows[:, protocol.IMU_INDEX["dt"]] = rng.uniform(0.004, 0.02, n)
    quat = rng.normal(size=(n, 4))
    rows[:, protocol.ROTVEC] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    rows[:, protocol.IMU_INDEX["nano"]] = np.arange(first, first + n)
    return rows


def as_datagrams(array: np.ndarray) -> list[bytes]:
    """The rows of a 2-D uint8 array as datagrams."""
    return [row.tobytes() for row in array]


def imu_wire(rows: np.ndarray) -> np.ndarray:
    """Rows as the app sends them: ``(n, 112)`` bytes of big-endian float32."""
    return np.frombuffer(rows.astype(">f4").tobytes(), np.uint8).reshape(len(rows), -1).copy()


def random_datagrams(rng: np.random.Generator, n: int, longest: int = 2048) -> list[bytes]:
    return [rng.bytes(length) for length in rng.integers(0, longest + 1, n)]


def flip_bits(rng: np.random.Generator, wire: np.ndarray) -> list[bytes]:
    """Each datagram with 1 to 8 of its bits flipped."""
    flipped = wire.copy()
    for row, count in zip(flipped, rng.integers(1, 9, len(wire))):
        bits = rng.choice(row.size * 8, count, replace=False)
        np.bitwise_xor.at(row, bits // 8, (1 << (bits % 8)).astype(np.uint8))
    return as_datagrams(flipped)


def resize(rng: np.random.Generator, datagrams: list[bytes]) -> list[bytes]:
    """Each datagram cut short (to 0 bytes or more) or padded with 1 to 200 random bytes."""
    out = []
    for datagram in datagrams:
        if rng.random() < 0.5:
            out.append(datagram[: rng.integers(0, len(datagram))])
        else:
            out.append(datagram + rng.bytes(int(rng.integers(1, 201))))
    return out


def imu_mutations(rng: np.random.Generator, kind: str, n: int, first: int) -> list[bytes]:
    """``n`` IMU datagrams of one mutation ``kind`` (``foreign``: valid ones, for the intruders)."""
    if kind == "random":
        return random_datagrams(rng, n)
    rows = valid_rows(rng, n, first)
    if kind == "bitflip":
        return flip_bits(rng, imu_wire(rows))
    if kind == "nonfinite":  # every field, every pattern, in turn
        wire = imu_wire(rows).view(">u4")
        cells = (first + np.arange(n)) % (len(protocol.IMU_FIELDS) * len(NONFINITE_BITS))
        wire[np.arange(n), cells % len(protocol.IMU_FIELDS)] = NONFINITE_BITS[cells // len(protocol.IMU_FIELDS)]
        return as_datagrams(wire.view(np.uint8))
    if kind == "byteswap":
        return [row.astype("<f4").tobytes() for row in rows]
    if kind == "resized":
        return resize(rng, as_datagrams(imu_wire(rows)))
    assert kind == "foreign"
    return as_datagrams(imu_wire(rows))


def audio_datagrams(rng: np.random.Generator, n: int) -> list[bytes]:
    """``n`` valid audio datagrams (any 2048 bytes are PCM), random so that each is distinct."""
    return [rng.bytes(protocol.AUDIO_DATAGRAM_SIZE) for _ in range(n)]


def audio_mutations(rng: np.random.Generator, kind: str, n: int, first: int) -> list[bytes]:
    """``n`` audio datagrams of one mutation ``kind``: most of a wrong size, flips and swaps still valid."""
    if kind == "random":
        return random_datagrams(rng, n)
    if kind == "imu_datagram":
        return as_datagrams(imu_wire(valid_rows(rng, n, first)))
    valid = audio_datagrams(rng, n)
    if kind == "resized":
        return resize(rng, valid)
    if kind == "bitflip":
        return flip_bits(rng, np.frombuffer(b"".join(valid), np.uint8).reshape(n, -1))
    if kind == "byteswap":
        return [np.frombuffer(d, "<i2").byteswap().tobytes() for d in valid]
    assert kind == "foreign"
    return valid


# ---------------------------------------------------------------------------------------- oracle


def imu_verdicts(datagrams: list[bytes]) -> list[str | None]:
    """Why each IMU datagram must be rejected (``None``: valid), by the protocol's rules, computed here
    with NumPy, apart from :func:`watchdemo.record.protocol.validate_imu`."""
    verdicts: list[str | None] = [protocol.REJECT_SIZE] * len(datagrams)
    sized = [i for i, d in enumerate(datagrams) if len(d) == protocol.IMU_DATAGRAM_SIZE]
    if not sized:
        return verdicts
    with np.errstate(invalid="ignore", over="ignore"):  # signalling NaNs, squares of huge values
        values = np.frombuffer(b"".join(datagrams[i] for i in sized), ">f4").reshape(len(sized), -1).astype(np.float64)
        w, x, y, z = (values[:, protocol.IMU_INDEX[f"rotvec_{a}"]] for a in "wxyz")
        norm_off = np.abs(np.sqrt(w * w + x * x + y * y + z * z) - 1.0) > protocol.QUATERNION_NORM_TOLERANCE
    dt = values[:, protocol.IMU_INDEX["dt"]]
    finite = np.isfinite(values).all(axis=1)
    for i, ok, quat_off, dt_value in zip(sized, finite, norm_off, dt):
        if not ok:
            verdicts[i] = protocol.REJECT_NONFINITE
        elif quat_off:
            verdicts[i] = protocol.REJECT_QUATERNION
        elif not 0.0 <= dt_value <= 1.0:
            verdicts[i] = protocol.REJECT_DT
        else:
            verdicts[i] = None
    return verdicts


def audio_verdicts(datagrams: list[bytes]) -> list[str | None]:
    return [None if len(d) == protocol.AUDIO_DATAGRAM_SIZE else protocol.REJECT_AUDIO_SIZE for d in datagrams]


# -------------------------------------------------------------------------------- the kernel's view


def udp_sockets() -> dict[int, tuple[int, int]]:
    """``rx_queue`` bytes and ``drops`` of every IPv4 UDP socket, by local port (``/proc/net/udp``)."""
    table = {}
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        table[int(fields[1].split(":")[1], 16)] = (int(fields[4].split(":")[1], 16), int(fields[-1]))
    return table


def kernel_drops(ports: dict[str, int]) -> dict[str, int]:
    table = udp_sockets()
    return {stream: table[port][1] for stream, port in ports.items()}


def wait_drained(ports: dict[str, int], process: subprocess.Popen, timeout_s: float = 60.0) -> None:
    """Return once the recorder has read every datagram waiting on its sockets."""
    deadline = time.monotonic() + timeout_s
    while any(udp_sockets()[port][0] for port in ports.values()):
        if process.poll() is not None:
            raise RuntimeError(f"the recorder exited ({process.returncode}) during the run")
        if time.monotonic() > deadline:
            raise RuntimeError("the recorder stopped reading its sockets")
        time.sleep(0.0005)


# ------------------------------------------------------------------------------------------- run


@dataclasses.dataclass
class Ledger:
    """What was sent on one stream and what must come of it."""

    sent: int = 0
    outcomes: collections.Counter = dataclasses.field(default_factory=collections.Counter)  # reason (None: kept)
    kinds: dict = dataclasses.field(default_factory=lambda: collections.defaultdict(collections.Counter))
    kept: Any = dataclasses.field(default_factory=hashlib.sha256)  # of the datagrams to keep, in order
    batch_drops: int = 0
    burst_sent: int = 0
    burst_drops: int = 0

    def book(self, kind: str, outcome: str | None, datagram: bytes) -> None:
        """One datagram sent, of mutation ``kind``, to be rejected for ``outcome`` (``None``: kept)."""
        self.sent += 1
        self.outcomes[outcome] += 1
        self.kinds[kind][outcome or "kept"] += 1
        if outcome is None:
            self.kept.update(datagram)

    def book_burst(self, reason: str, count: int, dropped: int) -> None:
        """A burst of ``count`` datagrams rejected for ``reason``, ``dropped`` of them by the kernel."""
        self.sent += count
        self.burst_sent += count
        self.burst_drops += dropped
        self.outcomes[reason] += count - dropped
        self.kinds["burst"][reason] += count - dropped
        self.kinds["burst"]["kernel_dropped"] += dropped


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind((WATCH_HOST, 0))
        return sock.getsockname()[1]


def bound(host: str) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((host, 0))
    return sock


def batch(
    rng: np.random.Generator, number: int, valid_per_batch: int, kinds: dict[str, dict[str, int]]
) -> Iterator[tuple[str, str, bytes]]:
    """One batch, shuffled: ``(stream, kind, datagram)``; ``kind`` ``valid`` for the watch's own."""
    first = number * 10_000
    items = [(IMU, "valid", d) for d in as_datagrams(imu_wire(valid_rows(rng, valid_per_batch, first)))]
    items += [(AUDIO, "valid", d) for d in audio_datagrams(rng, valid_per_batch)]
    for stream, mutate in ((IMU, imu_mutations), (AUDIO, audio_mutations)):
        for offset, (kind, n) in enumerate(kinds[stream].items()):
            items += [(stream, kind, d) for d in mutate(rng, kind, n, first + 1000 * (offset + 1))]
    return (items[i] for i in rng.permutation(len(items)))


class Fuzzer:
    """The watch's two sockets and the intruders' two, sending to one recorder process and keeping the ledgers."""

    def __init__(self, ports: dict[str, int], recorder: subprocess.Popen) -> None:
        self.ports, self.recorder = ports, recorder
        self.watch = {IMU: bound(WATCH_HOST), AUDIO: bound(WATCH_HOST)}
        self.intruders = [bound(OTHER_HOST), bound(WATCH_HOST)]  # another host; another program on the watch's
        self.ledgers = {IMU: Ledger(), AUDIO: Ledger()}

    def send_batch(self, items: list[tuple[str, str, bytes]]) -> None:
        """Book each datagram's fate by the oracle, send them all at full speed, wait until all are read."""
        before = kernel_drops(self.ports)
        for stream, verdicts in ((IMU, imu_verdicts), (AUDIO, audio_verdicts)):
            mine = [(kind, datagram) for s, kind, datagram in items if s == stream]
            ledger = self.ledgers[stream]
            for (kind, datagram), reason in zip(mine, verdicts([d for _, d in mine])):
                outcome = FOREIGN_SOURCE if kind == "foreign" else reason
                ledger.book(kind, outcome, datagram)
        for index, (stream, kind, datagram) in enumerate(items):
            sender = self.intruders[index % 2] if kind == "foreign" else self.watch[stream]
            sender.sendto(datagram, (WATCH_HOST, self.ports[stream]))
        wait_drained(self.ports, self.recorder)
        for stream, drops in kernel_drops(self.ports).items():
            self.ledgers[stream].batch_drops += drops - before[stream]

    def send_burst(self, stream: str, count: int) -> None:
        """``count`` datagrams of the stream's burst kind from the watch, without waiting: the kernel drops some."""
        size, reason = BURST[stream]
        before = kernel_drops(self.ports)[stream]
        datagram, address, sendto = bytes(size), (WATCH_HOST, self.ports[stream]), self.watch[stream].sendto
        for _ in range(count):
            sendto(datagram, address)
        wait_drained(self.ports, self.recorder)
        self.ledgers[stream].book_burst(reason, count, kernel_drops(self.ports)[stream] - before)

    def close(self) -> None:
        for sock in (*self.watch.values(), *self.intruders):
            sock.close()


def run_fuzz(
    workdir: Path,
    batches: int = 1000,
    valid_per_batch: int = VALID_PER_BATCH,
    scale: float = 1.0,
    bursts: int = 10,
    burst_size: int = 20_000,
    seed: int = 0,
) -> dict:
    """Fuzz a ``watchdemo record`` process (see the module docstring); return the figures and the checks.

    ``scale`` multiplies the mutations per batch of :data:`IMU_KINDS` and :data:`AUDIO_KINDS`.
    """
    rng = np.random.default_rng(seed)
    kinds = {stream: {k: max(1, round(n * scale)) for k, n in table.items()} for stream, table in
             ((IMU, IMU_KINDS), (AUDIO, AUDIO_KINDS))}
    ports = {IMU: free_port(), AUDIO: free_port()}
    out = workdir / "fuzz.mcap"
    recorder = subprocess.Popen(
        [sys.executable, "-m", "watchdemo.cli", "record", "--out", str(out), "--overwrite", "--quiet",
         "--host", WATCH_HOST, "--port", str(ports[IMU]), "--audio-port", str(ports[AUDIO])],
        stderr=subprocess.PIPE, text=True,
    )
    recorder.stderr.readline()  # "recording to ...: listening on ..."
    fuzzer = Fuzzer(ports, recorder)
    started = time.perf_counter()
    fuzzer.send_batch(list(batch(rng, 0, 1, {IMU: {}, AUDIO: {}})))  # the watch's first valid datagrams pair it
    burst_every = max(1, batches // max(bursts, 1))
    for number in range(1, batches + 1):
        fuzzer.send_batch(list(batch(rng, number, valid_per_batch, kinds)))
        if bursts and number % burst_every == 0 and number // burst_every <= bursts:
            for stream in (IMU, AUDIO):
                fuzzer.send_burst(stream, burst_size)
    sending_s = time.perf_counter() - started
    time.sleep(1.0)  # one more flush of the counters
    alive = recorder.poll() is None
    recorder.send_signal(signal.SIGTERM)
    exit_status = recorder.wait(timeout=120)
    last_line = recorder.stderr.read().strip().splitlines()[-1:]
    fuzzer.close()
    return check(out, fuzzer.ledgers, alive, exit_status, last_line, sending_s)


def check(
    out: Path, ledgers: dict[str, Ledger], alive: bool, exit_status: int, last_line: list[str], sending_s: float
) -> dict:
    """Read the session back (streaming: the audio runs to hundreds of MB) and hold it to the ledgers."""
    written = {IMU: hashlib.sha256(), AUDIO: hashlib.sha256()}
    count = {IMU: 0, AUDIO: 0}
    invalid_written = 0
    status: dict = {}
    for message in iter_messages(out, [TOPIC_IMU_RAW, TOPIC_AUDIO_RAW, TOPIC_STATUS]):
        if message.topic == TOPIC_STATUS:
            status = json.loads(message.data)
            continue
        stream = IMU if message.topic == TOPIC_IMU_RAW else AUDIO
        written[stream].update(message.data)
        count[stream] += 1
        valid = protocol.validate_imu(message.data)[1] is None if stream == IMU else len(message.data) == 2048
        invalid_written += not valid
    with open(out, "rb") as stream:
        finalised = make_reader(stream).get_summary() is not None
    expected_rejected: collections.Counter = collections.Counter()
    for ledger in ledgers.values():
        expected_rejected.update({reason: n for reason, n in ledger.outcomes.items() if reason is not None})
    expected_rejected = +expected_rejected  # without zero counts
    rejected = {reason: n for reason, n in status.get("rejected", {}).items() if n}
    sent = sum(ledger.sent for ledger in ledgers.values())
    drops = sum(ledger.batch_drops + ledger.burst_drops for ledger in ledgers.values())
    counted = status.get("accepted", 0) + status.get("audio_datagrams", 0) + sum(rejected.values())
    streams = {
        stream: {
            "sent": ledger.sent,
            "sent_valid": ledger.kinds["valid"].total(),
            "sent_mutated": ledger.sent - ledger.kinds["valid"].total(),
            "valid_by_oracle": ledger.outcomes[None],  # the valid ones sent, and the mutations still valid
            "kept": count[stream],
            "identical": written[stream].hexdigest() == ledger.kept.hexdigest(),
            "kernel_drops_in_batches": ledger.batch_drops,
            "burst_sent": ledger.burst_sent,
            "kernel_drops_in_bursts": ledger.burst_drops,
            "by_kind": {kind: dict(outcomes) for kind, outcomes in ledger.kinds.items()},
        }
        for stream, ledger in ledgers.items()
    }
    checks = {
        "recorder_alive_to_the_end": alive,
        "recorder_exit_status_0": exit_status == 0,
        "file_finalised": finalised,
        "no_invalid_written": invalid_written == 0,
        "every_valid_kept_identical": all(s["identical"] and s["kept"] == s["valid_by_oracle"] for s in streams.values()),
        "no_kernel_drops_in_batches": all(s["kernel_drops_in_batches"] == 0 for s in streams.values()),
        "counts_match_oracle": status.get("accepted") == ledgers[IMU].outcomes[None]
        and status.get("audio_datagrams") == ledgers[AUDIO].outcomes[None]
        and rejected == dict(expected_rejected),
        "sent_equals_counted_plus_kernel_drops": sent == counted + drops,
    }
    checks["passed"] = all(checks.values())
    return {
        "sent": sent,
        "invalid_written": invalid_written,
        "kernel_drops": drops,
        "recorder_counts": {"accepted": status.get("accepted"), "audio_datagrams": status.get("audio_datagrams"),
                            "rejected": rejected},
        "streams": streams,
        "checks": checks,
        "sending_seconds": round(sending_s, 1),
        "file_bytes": out.stat().st_size,
        "recorder_last_line": last_line[0] if last_line else "",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", type=int, default=1000, help="batches of 100 valid + 800 mutated per stream (default 1000)")
    parser.add_argument("--bursts", type=int, default=10, help="bursts per stream (default 10)")
    parser.add_argument("--burst-size", type=int, default=20_000, help="datagrams per burst (default 20000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=RESULTS, help=f"JSON results (default: {RESULTS})")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        result = run_fuzz(Path(tmp), args.batches, bursts=args.bursts, burst_size=args.burst_size, seed=args.seed)
    for stream, figures in result["streams"].items():
        print(f"{stream:5}: sent {figures['sent_mutated']} mutated + {figures['sent_valid']} valid; valid by the oracle "
              f"{figures['valid_by_oracle']}, kept {figures['kept']} (identical: {figures['identical']}); kernel drops "
              f"{figures['kernel_drops_in_batches']} in batches, {figures['kernel_drops_in_bursts']} of "
              f"{figures['burst_sent']} in bursts")
    print(f"recorder counts {result['recorder_counts']}; invalid written {result['invalid_written']}; "
          f"{result['sending_seconds']:.0f} s")
    print("checks: " + ", ".join(f"{k} {v}" for k, v in result["checks"].items()))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"benchmark": "fuzz_recorder", "cpu_count": os.cpu_count(), **result}, indent=1) + "\n")
    print(f"wrote {args.out}")
    sys.exit(0 if result["checks"]["passed"] else 1)


if __name__ == "__main__":
    main()
