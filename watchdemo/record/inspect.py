"""Summarise a session file: how long, how many samples, how regular, what was rejected, calibration,
and what could not be read back (a cut end, damaged chunks)."""

from __future__ import annotations

from typing import Any

import numpy as np

from watchdemo.record import protocol
from watchdemo.record.session_io import Loss, SessionData

#: Receive-time gaps longer than this are listed.
GAP_THRESHOLD_S = 0.1
#: Lost ranges listed in the text summary (the JSON has them all).
_RANGES_SHOWN = 5
#: Metadata keys shown as they are.
_METADATA_SHOWN = ("subject", "upper_arm_m", "lower_arm_m", "handedness", "app_version", "started_utc", "ended_utc")


def summarize(data: SessionData) -> dict[str, Any]:
    """A JSON-able summary of a session (what ``watchdemo inspect --json`` prints)."""
    times_s = (data.receive_time_ns - data.receive_time_ns[0]) / 1e9 if len(data.receive_time_ns) else np.zeros(0)
    duration_s = float(times_s[-1]) if len(times_s) else 0.0
    intervals = np.diff(times_s)
    gap_at = np.flatnonzero(intervals > GAP_THRESHOLD_S)
    metadata = data.metadata
    summary: dict[str, Any] = {
        "path": str(data.path),
        "complete": data.complete,
        **loss_summary(data.lost, int(data.receive_time_ns[0]) if len(data.receive_time_ns) else None),
        "duration_s": duration_s,
        "samples": len(data.fields),
        "mean_rate_hz": (len(times_s) - 1) / duration_s if duration_s > 0 else 0.0,
        "gaps": [{"at_s": float(times_s[i]), "length_s": float(intervals[i])} for i in gap_at],
        "rejected": metadata.get("rejected", {}),
        "paired": metadata.get("paired", {}),
        "clock_backwards": metadata.get("clock_backwards", 0),
        "calibration": _calibration(data.fields),
        "placement": data.placement.to_dict(),
        "events": len(data.events),
        "audio_s": len(data.audio) / protocol.AUDIO_SAMPLE_RATE_HZ,
        "channels": {topic: vars(info) for topic, info in data.channels.items()},
    }
    summary.update({key: metadata[key] for key in _METADATA_SHOWN if metadata.get(key) not in (None, "")})
    return summary


def loss_line(lost: Loss, origin_ns: int | None) -> str | None:
    """One line on what was lost (None when nothing was): for the notes of any stage that reads a session."""
    if not (lost.damaged or lost.truncated):
        return None
    summary = loss_summary(lost, origin_ns)
    what = " and ".join(word for word, flag in (("damaged", lost.damaged), ("cut short", lost.truncated)) if flag)
    where = ", ".join(
        f"{part['start_s']:.2f}-{part['end_s']:.2f} s" for part in summary["lost_ranges"] if part["start_s"] is not None
    )
    count = f"{'' if lost.exact else '~'}{lost.lost_messages}"
    return f"{what}: lost {lost.lost_seconds:.2f} s, {count} messages{' at ' + where if where else ''}; the rest was used"


def loss_summary(lost: Loss, origin_ns: int | None) -> dict[str, Any]:
    """What was lost, JSON-able (the loss keys of ``inspect --json``, for any stage that reports them);
    times in seconds from ``origin_ns`` (the first sample, as the gaps'), or from the first loss."""
    starts = [part.start_ns for part in lost.ranges if part.start_ns is not None]
    origin = origin_ns if origin_ns is not None else min(starts, default=0)
    return {
        "truncated": lost.truncated,
        "damaged": lost.damaged,
        "lost_seconds": lost.lost_seconds,
        "lost_messages": lost.lost_messages,
        "lost_exact": lost.exact,
        "lost_ranges": [
            {
                "start_s": None if part.start_ns is None else (part.start_ns - origin) / 1e9,
                "end_s": None if part.end_ns is None else (part.end_ns - origin) / 1e9,
                "messages": part.messages,
                "exact": part.exact,
                "cut": part.cut,
            }
            for part in lost.ranges
        ],
        "unreadable": [
            {"offset": part.offset, "bytes": part.length, "held": part.held, "cut": part.cut} for part in lost.damage
        ],
    }


def _calibration(fields: np.ndarray) -> dict[str, Any]:
    """The calibration the watch reported in its last sample."""
    if not len(fields):
        return {"calibrated": False}
    last = protocol.ImuSample._make(fields[-1].tolist())
    if not protocol.is_calibrated(last):
        return {"calibrated": False}
    pressure = fields[:, protocol.IMU_INDEX["pressure"]]
    return {
        "calibrated": True,
        "quaternion_wxyz": [last.fwd_w, last.fwd_x, last.fwd_y, last.fwd_z],
        "pressure_hpa": last.cal_pressure,
        "mean_relative_pressure_hpa": float(np.mean(pressure - last.cal_pressure)),
    }


def format_summary(summary: dict[str, Any]) -> str:
    """The summary as a few lines of text for people."""
    rejected = summary["rejected"]
    total_rejected = sum(rejected.values())
    reasons = ", ".join(f"{k} {v}" for k, v in rejected.items() if v)
    gaps = summary["gaps"]
    lines = [
        f"{summary['path']}{_condition(summary)}",
        *_loss_lines(summary),
        f"  duration     {summary['duration_s']:.2f} s",
        f"  samples      {summary['samples']}",
        f"  mean rate    {summary['mean_rate_hz']:.1f} Hz",
        f"  gaps >{GAP_THRESHOLD_S * 1000:.0f} ms  {len(gaps)}"
        + (f" (longest {max(g['length_s'] for g in gaps) * 1000:.0f} ms)" if gaps else ""),
        f"  rejected     {total_rejected}" + (f" ({reasons})" if reasons else ""),
        f"  clock back   {summary['clock_backwards']}",
    ]
    if summary["paired"]:
        lines.append("  paired       " + ", ".join(f"{stream} {source}" for stream, source in summary["paired"].items()))
    calibration = summary["calibration"]
    if calibration["calibrated"]:
        quaternion = ", ".join(f"{v:.4f}" for v in calibration["quaternion_wxyz"])
        lines.append(f"  calibration  quaternion ({quaternion}), pressure {calibration['pressure_hpa']:.2f} hPa")
    else:
        lines.append("  calibration  none")
    placement = summary["placement"]
    lines.append(
        f"  placement    shoulder {tuple(round(v, 3) for v in placement['shoulder'])} m, "
        f"facing {np.degrees(placement['facing_rad']):.1f} deg, scale {placement['scale']}, offset {tuple(placement['offset'])}"
    )
    for key in _METADATA_SHOWN:
        if key in summary:
            lines.append(f"  {key:<12} {summary[key]}")
    if summary["audio_s"]:
        lines.append(f"  audio        {summary['audio_s']:.1f} s")
    lines.append(f"  events       {summary['events']}")
    lines.append("  channels")
    for topic, info in summary["channels"].items():
        schema = f", schema {info['schema']}" if info["schema"] else ""
        lines.append(f"    {topic:<18} {info['messages']:>8} messages  ({info['encoding']}{schema})")
    return "\n".join(lines)


def _condition(summary: dict[str, Any]) -> str:
    """After the path: whether the file was damaged, cut short, or both (nothing if whole)."""
    parts = []
    if summary["damaged"]:
        parts.append("damaged: unreadable parts skipped, the rest recovered")
    if summary["truncated"] or not (summary["complete"] or summary["damaged"]):
        parts.append("cut short: recovered up to the last flushed chunk")
    return f"  ({'; '.join(parts)})" if parts else ""


def _loss_lines(summary: dict[str, Any]) -> list[str]:
    """What was lost and where, for a file with unreadable parts (none for a whole file)."""
    if not summary["unreadable"]:
        return []
    about = "" if summary["lost_exact"] else "~"
    ranges = ", ".join(_range_text(r) for r in summary["lost_ranges"][:_RANGES_SHOWN])
    more = len(summary["lost_ranges"]) - _RANGES_SHOWN
    held = ", ".join(sorted({part["held"] for part in summary["unreadable"]}))
    unreadable_bytes = sum(part["bytes"] for part in summary["unreadable"])
    return [
        f"  lost         {summary['lost_seconds']:.2f} s, {about}{summary['lost_messages']} messages"
        + (f" at {ranges}" if ranges else "")
        + (f" and {more} more" if more > 0 else ""),
        f"  unreadable   {len(summary['unreadable'])} part(s), {unreadable_bytes} bytes ({held})",
    ]


def _range_text(lost_range: dict[str, Any]) -> str:
    start, end = lost_range["start_s"], lost_range["end_s"]
    where = "?" if start is None else f"{start:.2f}-{end:.2f} s"
    return where + (" (cut)" if lost_range["cut"] else "")
