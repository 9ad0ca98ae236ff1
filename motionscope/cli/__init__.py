"""The ``motionscope`` command.

Each subcommand lives in its own module in this package and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a callable taking the
parsed ``argparse.Namespace`` and returning an exit code. Conventions for every subcommand:
logs and progress on stderr, results on stdout, ``--json`` for machine-readable output,
exit code 2 for bad usage or bad input with a one-line reason that names the file.
"""

from __future__ import annotations

import time

#: When the command started (before any import of its own): ``view`` reports its first frame
#: against it.
STARTED = time.perf_counter()

import argparse  # noqa: E402
import importlib  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402

from motionscope import __version__  # noqa: E402
from motionscope.cli.common import UserError, log  # noqa: E402

# Subcommand modules, in the order ``--help`` lists them.
SUBCOMMAND_MODULES: list[str] = [
    "info",
    "export",
    "tokenizer",
    "render",
    "demo",
    "view",
    "study",
    "judge",
    "align",
    "rate",
    "fit",
    "procedural",
    "stats",
    "filter",
    "serve",
    "debug_fit",
    "scrub_tokens",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="motionscope",
        description="Toolkit and viewer for human-motion research.",
    )
    parser.add_argument("--version", action="version", version=f"motionscope {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(f"motionscope.cli.{name}").register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except UserError as err:
        log(f"error: {err}")
        return 2
    except KeyboardInterrupt:
        log("interrupted")
        return 130
    except BrokenPipeError:
        # The reader of stdout went away (``motionscope info --json | head``): stop quietly,
        # like other Unix tools, and keep Python from complaining again at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
