"""The ``warehouse-rl`` command line.

Each command lives in its own module under ``warehouse_rl.commands`` with a
``register(subparsers)`` function that adds its sub-parser and sets
``func`` (called with the parsed arguments) as the parser default.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys

from warehouse_rl import determinism
from warehouse_rl.experiments.runs import Stopped

COMMAND_MODULES = (
    "plan", "reproduce", "sweep", "train", "evaluate",
)
"""Modules (under ``warehouse_rl.commands``) that register a sub-command, in help order."""


def plain(text: str) -> str:
    """Docstring text without its reStructuredText markup: ````x```` and ``:class:`x``` become ``x``."""
    text = re.sub(r":(?:class|func|meth|data|mod|attr):`~?([^`]+)`", r"\1", text)
    return re.sub(r"``([^`]+)``", r"\1", text)


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Help with descriptions as written (paragraphs kept) and without reStructuredText markup."""

    def _format_text(self, text: str) -> str:
        return super()._format_text(plain(text))

    def _expand_help(self, action) -> str:
        return plain(super()._expand_help(action))


class _Parser(argparse.ArgumentParser):
    """An argument parser whose mistakes are one line: ``warehouse-rl train: error: ...`` (exit 2)."""

    def __init__(self, *args, **kwargs):
        kwargs["formatter_class"] = _Formatter
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from warehouse_env import __version__

    parser = _Parser(
        prog="warehouse-rl",
        description="Train, evaluate and plan in the multi-robot warehouse (Dalbom and Eriksson, 2019).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--determinism", choices=determinism.MODES, default=None,
                        help="fast: this CPU's fastest kernels, runs repeat bit for bit on this machine; portable: "
                             "kernels that give the same bits on any x86-64 CPU, slower (default: "
                             f"${determinism.VARIABLE}, else fast; docs/determinism.md)")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(f"warehouse_rl.commands.{name}").register(subparsers)
    return parser


def _os_error(err: OSError) -> str:
    """An OSError as one line that names the file: ``runs/x: Is a directory``."""
    if err.filename is None:
        return str(err)
    return f"{err.filename}: {err.strerror or err}"


EXTRAS = {"torch": "train", "tqdm": "train", "matplotlib": "train", "PIL": "train", "stable_baselines3": "sb3",
          "sb3_contrib": "sb3", "pygame": "render", "tensorboard": "train"}
"""The extra of this package that installs each optional module."""


def _missing_extra(err: ModuleNotFoundError) -> str:
    """A missing optional module as the one line that says which extra to install."""
    top = (err.name or "").split(".")[0]
    if top not in EXTRAS:
        return str(err)
    return (f"this needs the {top} package, which the {EXTRAS[top]!r} extra installs: "
            f"pip install \"warehouse-env[{EXTRAS[top]}]\"")


def main(argv: list[str] | None = None) -> int:
    """Run one command; a mistake in its input is one ``warehouse-rl COMMAND: error: ...`` line and exit 2."""
    args = build_parser().parse_args(argv)
    try:
        if args.determinism is not None:
            determinism.use(args.determinism)  # first: torch reads its settings at its first computation
        determinism.require()
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # here, so that a closed pipe (``| head``) is caught below, not at exit
        return code
    except ModuleNotFoundError as err:
        message = _missing_extra(err)
    except (ValueError, TypeError) as err:
        message = str(err)
    except determinism.DeterminismError as err:
        message = str(err)
    except OSError as err:
        if isinstance(err, BrokenPipeError):  # the reader went away (``| head``): stop quietly
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
        message = _os_error(err)
    except Stopped:  # stopped cleanly by a signal; the command has said what it saved
        return 130
    except KeyboardInterrupt:
        print(f"warehouse-rl {args.command}: interrupted; what it had saved stands (the files it writes "
              "are replaced whole or not at all): run it again with --resume to continue", file=sys.stderr)
        return 130
    print(f"warehouse-rl {args.command}: error: {message}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
