"""Command-line option types and option groups that several stages' commands share.

argparse ``type=`` functions raise ``ArgumentTypeError`` with a message that says what was
expected, so a bad value is one line and exit status 2.
"""

from __future__ import annotations

import argparse
import math

from watchdemo.core.placement import DEFAULT_PLACEMENT, Placement


def xyz(text: str) -> tuple[float, float, float]:
    """argparse type: ``"X,Y,Z"`` as three finite floats."""
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} is not three comma-separated numbers such as 0.2,0.1,0.45")
    return values  # type: ignore[return-value]


def port_number(text: str) -> int:
    """argparse type: a UDP port, 0..65535 (0: pick a free one)."""
    if not text.isdigit() or int(text) > 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number (0..65535)")
    return int(text)


def positive_int(text: str) -> int:
    """argparse type: a whole number of at least 1."""
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive integer")
    return int(text)


def count(text: str) -> int:
    """argparse type: a whole number of at least 0."""
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r} is not a non-negative integer")
    return int(text)


def _number(kind: type, low: float, high: float, what: str):
    """An argparse type for a ``kind`` number in [low, high]."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = None
        if value is None or not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}")
        return value

    return parse


positive = _number(float, 1e-9, math.inf, "a positive number")
probability = _number(float, 0.0, 0.99, "a loss probability in [0, 0.99]")
arm_length = _number(float, 0.05, 1.0, "an arm segment length in metres (0.05..1)")


def add_placement_options(parser: argparse.ArgumentParser, unless: str | None = None) -> None:
    """Options that say where the person stood in the env world frame (see :class:`Placement`).

    ``unless``: where the command places the person when no option is given (then
    :func:`placement_from_args` returns None); default :data:`DEFAULT_PLACEMENT`.
    """
    title = "placement in the robot's world (metres, env world frame)"
    group = parser.add_argument_group(title, None if unless is None else f"without these: {unless}")
    default = DEFAULT_PLACEMENT
    said = "(default: %(default)s)" if unless is None else "(default: see above)"

    def value(given):  # with ``unless``, nothing given stays None
        return given if unless is None else None

    group.add_argument("--shoulder", type=xyz, default=value(default.shoulder), metavar="X,Y,Z",
                       help=f"left shoulder position {said}")
    group.add_argument("--facing", type=float, default=value(math.degrees(default.facing_rad)), metavar="DEG",
                       help=f"direction the person faced, degrees about z from the world's +x {said}")
    group.add_argument("--scale", type=positive, default=value(default.scale),
                       help=f"scale applied to arm positions before placing them {said}")
    group.add_argument("--offset", type=xyz, default=value(default.offset), metavar="X,Y,Z",
                       help=f"offset added after placing {said}")


def placement_from_args(args: argparse.Namespace) -> Placement | None:
    """The :class:`Placement` given by :func:`add_placement_options` (None: none given, see ``unless``)."""
    given = {"shoulder": args.shoulder, "facing": args.facing, "scale": args.scale, "offset": args.offset}
    if all(value is None for value in given.values()):
        return None
    base = DEFAULT_PLACEMENT
    return Placement(
        shoulder=base.shoulder if args.shoulder is None else args.shoulder,
        facing_rad=base.facing_rad if args.facing is None else math.radians(args.facing),
        scale=base.scale if args.scale is None else args.scale,
        offset=base.offset if args.offset is None else args.offset,
    )
