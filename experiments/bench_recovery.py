"""Recovery from damaged session files: byte flips and zeroed stretches in a 30-minute recording.

The recording is a virtual session written as ``watchdemo record`` writes it (counters and a
flush, so a chunk, every half second), by the recovery tests' own helpers, which also read what
each chunk holds with the ``mcap`` package from the undamaged file. Each trial damages a copy
(one byte flipped at a random position anywhere in the file, or 5 KB zeroed) and reads it with
``read_session``; it passes if what comes back is every message of every untouched chunk, byte
for byte, in order, and nothing else.

Target (issue: recovery chunk by chunk): a flip anywhere loses at most the chunk it hit
(<= 0.5 s of recording), and the loss is reported.

    .venv/bin/python experiments/bench_recovery.py                 # 30 min, 200 flips, 20 zeroings
    .venv/bin/python experiments/bench_recovery.py --seconds 120 --flips 50 --zeroings 5
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from tests.test_session_recovery import (  # noqa: E402
    Recording,
    read_truth,
    record_like_the_recorder,
    recovered,
)
from watchdemo.record import session_io as sio  # noqa: E402

RESULTS = ROOT / "experiments" / "results" / "bench_recovery.json"
ZEROED_BYTES = 5120


def touched_chunks(recording: Recording, start: int, stop: int) -> list[int]:
    """The chunks whose record overlaps the bytes ``[start, stop)``."""
    return [i for i, c in enumerate(recording.chunks) if c.offset < stop and start < c.offset + c.length]


def trial(recording: Recording, metadata: dict, path: Path, start: int, stop: int, fill: bytes) -> dict:
    """Damage ``[start, stop)`` of a copy (XOR with ``fill``), read it, compare with the truth
    (the chunks' messages and the undamaged file's ``metadata``)."""
    data = bytearray(recording.data)
    data[start:stop] = bytes(a ^ b for a, b in zip(data[start:stop], fill))
    path.write_bytes(data)
    began = time.perf_counter()
    session = sio.read_session(path, keep_messages=True)
    read_s = time.perf_counter() - began
    touched = touched_chunks(recording, start, stop)
    got = recovered(session)
    lost_imu = [m[1] for i in touched for m in recording.chunks[i].messages if m[0] == sio.TOPIC_IMU_RAW]
    return {
        "offset": start,
        "touched_chunks": len(touched),
        # A flip in a chunk's start/end time fields (not covered by its CRC, not used) loses nothing.
        "outcome": "lost nothing" if got == recording.messages else "lost its chunks" if got == recording.without(*touched) else "WRONG",
        "true_lost_messages": len(recording.messages) - len(got),
        "true_lost_imu_s": (max(lost_imu) - min(lost_imu)) / 1e9 if got != recording.messages and lost_imu else 0.0,
        "reported_lost_seconds": session.lost.lost_seconds,
        "reported_lost_messages": session.lost.lost_messages,
        "reported_exact": session.lost.exact,
        "reported_held": sorted({part.held for part in session.lost.damage}),
        "metadata_changed": session.metadata != metadata,
        "read_s": read_s,
    }


def summarize(trials: list[dict]) -> dict:
    """Worst case and tallies over trials."""
    return {
        "trials": len(trials),
        "wrong": sum(t["outcome"] == "WRONG" for t in trials),
        "lost_nothing": sum(t["outcome"] == "lost nothing" for t in trials),
        "lost_their_chunks": sum(t["outcome"] == "lost its chunks" for t in trials),
        "detected": sum(bool(t["reported_held"]) for t in trials),
        "worst_reported_lost_seconds": max(t["reported_lost_seconds"] for t in trials),
        "worst_true_lost_imu_s": max(t["true_lost_imu_s"] for t in trials),
        "worst_true_lost_messages": max(t["true_lost_messages"] for t in trials),
        "worst_reported_lost_messages": max(t["reported_lost_messages"] for t in trials),
        "worst_message_count_error": max(abs(t["reported_lost_messages"] - t["true_lost_messages"]) for t in trials),
        "metadata_changed_undetected": sum(t["metadata_changed"] and "metadata" not in t["reported_held"] for t in trials),
        "read_s_mean": float(np.mean([t["read_s"] for t in trials])),
        "read_s_max": max(t["read_s"] for t in trials),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=1800.0, help="length of the virtual session (default: 1800)")
    parser.add_argument("--flips", type=int, default=200, help="random single-byte flips (default: 200)")
    parser.add_argument("--zeroings", type=int, default=20, help="random 5 KB zeroed stretches (default: 20)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=RESULTS, help=f"JSON results (default: {RESULTS})")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        path, damaged = Path(tmp) / "session.mcap", Path(tmp) / "damaged.mcap"
        record_like_the_recorder(path, seconds=args.seconds)
        recording = read_truth(path)
        began = time.perf_counter()
        whole = sio.read_session(path)
        whole_read_s = time.perf_counter() - began
        size = len(recording.data)
        flips = [trial(recording, whole.metadata, damaged, int(at), int(at) + 1, bytes([int(rng.integers(1, 256))]))
                 for at in rng.integers(0, size, args.flips)]
        zeroed = [int(at) for at in rng.integers(0, size - ZEROED_BYTES, args.zeroings)]  # XOR with themselves
        zeroings = [trial(recording, whole.metadata, damaged, at, at + ZEROED_BYTES, recording.data[at : at + ZEROED_BYTES])
                    for at in zeroed]
    chunk_spans = [(max(c.times) - min(c.times)) / 1e9 for c in recording.chunks]
    report = {
        "benchmark": "recovery",
        "cpu_count": os.cpu_count(),
        "recording_s": (whole.receive_time_ns[-1] - whole.receive_time_ns[0]) / 1e9,
        "samples": len(whole.fields),
        "file_bytes": size,
        "chunks": len(recording.chunks),
        "longest_chunk_s": max(chunk_spans),
        "whole_read_s": whole_read_s,
        "flips": summarize(flips),
        "zeroed_5kb": summarize(zeroings),
        "flip_trials": flips,
        "zeroing_trials": zeroings,
    }
    print(f"{report['recording_s'] / 60:.1f} min recording, {report['samples']} samples, {size / 1e6:.1f} MB, "
          f"{report['chunks']} chunks (longest {report['longest_chunk_s']:.3f} s); whole file read in {whole_read_s:.2f} s")
    for name in ("flips", "zeroed_5kb"):
        s = report[name]
        print(f"{name}: {s['trials']} trials, wrong {s['wrong']}, lost only the damaged chunks {s['lost_their_chunks']}, "
              f"lost nothing {s['lost_nothing']}; worst loss {s['worst_true_lost_imu_s']:.3f} s of IMU "
              f"({s['worst_true_lost_messages']} messages), reported {s['worst_reported_lost_seconds']:.3f} s; "
              f"worst count error {s['worst_message_count_error']} messages; metadata changed undetected "
              f"{s['metadata_changed_undetected']}; read {s['read_s_mean']:.2f} s mean, {s['read_s_max']:.2f} s max")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
