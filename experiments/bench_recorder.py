"""Benchmark of ``watchdemo record`` over loopback UDP: kept fraction at a high rate, CPU use at 50 Hz.

The watch sends at most about 90 datagrams per second; the recorder must keep every one of 2,000
per second for 30 s, and cost little at the watch's own rates. Each run starts ``watchdemo record``
as its own process, sends distinct valid datagrams at a steady rate from this process, stops the
recorder with SIGTERM, and compares the file with what was sent. CPU time is the recorder
process's user + system time (from /proc) while the datagrams were being sent.

    .venv/bin/python experiments/bench_recorder.py            # 2000/s for 30 s, 50/s for 20 s
    .venv/bin/python experiments/bench_recorder.py --seconds 5 --idle-seconds 5
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from watchdemo.record import protocol
from watchdemo.record.session_io import read_session

RESULTS = Path(__file__).parent / "results" / "bench_recorder.json"


def datagrams(n: int) -> list[bytes]:
    """``n`` distinct valid datagrams (the sample number is in ``nano``)."""
    rows = np.zeros((n, 28), dtype=np.float32)
    rows[:, protocol.IMU_INDEX["dt"]] = 0.0005
    rows[:, protocol.IMU_INDEX["rotvec_w"]] = 1.0
    rows[:, protocol.IMU_INDEX["nano"]] = np.arange(n)
    rows[:, protocol.IMU_INDEX["gyro_x"]] = np.random.default_rng(0).normal(size=n)
    return [protocol.encode_imu(row) for row in rows]


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def run(rate_hz: float, seconds: float, workdir: Path) -> dict:
    """Record ``rate_hz`` datagrams per second for ``seconds``; return what was kept and the CPU used."""
    port, out = free_port(), workdir / f"bench-{int(rate_hz)}.mcap"
    recorder = subprocess.Popen(
        [sys.executable, "-m", "watchdemo.cli", "record", "--out", str(out), "--overwrite", "--quiet",
         "--host", "127.0.0.1", "--port", str(port)],
        stderr=subprocess.PIPE, text=True,
    )
    recorder.stderr.readline()  # "recording to ...: listening on ..."
    sent = datagrams(int(rate_hz * seconds))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        cpu_before, start = cpu_seconds(recorder.pid), time.perf_counter()
        for i, datagram in enumerate(sent):
            delay = start + i / rate_hz - time.perf_counter()
            if delay > 0.0002:
                time.sleep(delay)
            sock.sendto(datagram, ("127.0.0.1", port))
        wall = time.perf_counter() - start
        cpu = cpu_seconds(recorder.pid) - cpu_before
    time.sleep(0.5)
    recorder.send_signal(signal.SIGTERM)
    recorder.wait(timeout=30)
    data = read_session(out)
    received = [protocol.encode_imu(row) for row in data.fields]
    return {
        "rate_hz": rate_hz,
        "seconds": seconds,
        "sent": len(sent),
        "kept": len(received),
        "kept_fraction": len(received) / len(sent),
        "identical": received == sent,
        "achieved_send_rate_hz": len(sent) / wall,
        "recorder_cpu_percent_of_one_core": 100 * cpu / wall,
        "file_bytes": out.stat().st_size,
        "bytes_per_sample": out.stat().st_size / max(1, len(received)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=2000.0, help="high rate, datagrams/s (default: 2000)")
    parser.add_argument("--seconds", type=float, default=30.0, help="length of the high-rate run (default: 30)")
    parser.add_argument("--idle-rate", type=float, default=50.0, help="watch-like rate for the CPU figure (default: 50)")
    parser.add_argument("--idle-seconds", type=float, default=20.0, help="length of that run (default: 20)")
    parser.add_argument("--out", type=Path, default=RESULTS, help=f"JSON results (default: {RESULTS})")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        runs = [run(args.rate, args.seconds, Path(tmp)), run(args.idle_rate, args.idle_seconds, Path(tmp))]
    for result in runs:
        print(
            f"{result['rate_hz']:6.0f} Hz for {result['seconds']:.0f} s: kept {result['kept']}/{result['sent']} "
            f"({100 * result['kept_fraction']:.2f}%, identical: {result['identical']}), "
            f"recorder CPU {result['recorder_cpu_percent_of_one_core']:.1f}% of one core, "
            f"{result['bytes_per_sample']:.0f} bytes/sample"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"benchmark": "recorder", "cpu_count": os.cpu_count(), "runs": runs}, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
