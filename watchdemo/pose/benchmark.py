"""Streaming speed of the pose model: datagrams fed one at a time, as the live watch sends them."""

from __future__ import annotations

import time

import numpy as np

from watchdemo.pose.inference import STREAM_MC_SAMPLES, PosePredictor


def benchmark_streaming(
    predictor: PosePredictor,
    fields: np.ndarray,
    upper_arm_m: float,
    lower_arm_m: float,
    mc_samples: int = STREAM_MC_SAMPLES,
    warmup: int = 20,
) -> dict[str, float]:
    """Push every datagram of ``fields`` through a streaming predictor; time each prediction.

    Returns ``hz`` (predictions per second over the timed run), ``p50_ms`` and ``p99_ms`` (latency
    of one prediction, feature computation included), ``mc_samples`` and ``n_predictions``.
    """
    stream = predictor.stream(upper_arm_m, lower_arm_m, mc_samples=mc_samples)
    for row in fields[:warmup]:
        stream.push(row)
    latencies = []
    started = time.perf_counter()
    for row in fields[warmup:]:
        before = time.perf_counter()
        stream.push(row)
        latencies.append(time.perf_counter() - before)
    elapsed = time.perf_counter() - started
    latencies_ms = 1000 * np.asarray(latencies)
    return {
        "hz": len(latencies) / elapsed,
        "p50_ms": float(np.percentile(latencies_ms, 50)),
        "p99_ms": float(np.percentile(latencies_ms, 99)),
        "mc_samples": int(mc_samples),
        "n_predictions": len(latencies),
    }
