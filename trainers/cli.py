"""The ``warehouse-rl`` command line.

Each command lives in its own module under ``trainers.commands`` with a
``register(subparsers)`` function that adds its sub-parser and sets
``func`` (called with the parsed arguments) as the parser default.
"""

from __future__ import annotations

import argparse
import importlib
import sys

COMMAND_MODULES = (
    "plan", "reproduce", "sweep", "train",
)
"""Modules (under ``trainers.commands``) that register a sub-command, in help order."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="warehouse-rl",
        description="Train, evaluate and plan in the multi-robot warehouse (Dalbom and Eriksson, 2019).",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"trainers.commands.{name}").register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, TypeError, FileNotFoundError) as err:
        print(f"warehouse-rl {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
