"""The ``watchdemo`` command: one subcommand per job.

Each stage registers its own subcommands from a small ``*_cli`` module, so this file only wires
them together. Those modules import nothing heavy at import time (no torch, no MuJoCo): heavy
imports happen inside the command functions, so ``watchdemo --help`` and ``watchdemo record`` start fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import NoReturn

from watchdemo import __version__
from watchdemo.core.errors import UserError

#: Modules that each define ``register(subparsers)`` and set ``func`` on the parsers they add.
COMMAND_MODULES = (
    "watchdemo.record.cli",
    "watchdemo.record.voice_cli",
    "watchdemo.envs.cli",
    "watchdemo.sim.cli",
    "watchdemo.pose.cli",
    "watchdemo.demos.build_cli",
    "watchdemo.policies.cli",
    "watchdemo.sweep.cli",
    "watchdemo.live.cli",
    "watchdemo.quickstart",
)


class OneLineErrorParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (and a pointer to ``--help``), exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """Return the full argument parser with every stage's subcommands."""
    parser = OneLineErrorParser(
        prog="watchdemo",
        description="Teach a robot by demonstration with a smartwatch.",
    )
    parser.add_argument("--version", action="version", version=f"watchdemo {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the process exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return 2
    try:
        status = args.func(args)
    except UserError as error:
        print(f"watchdemo {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"watchdemo {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(status or 0)


if __name__ == "__main__":
    sys.exit(main())
