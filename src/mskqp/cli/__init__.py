"""The ``mskqp`` command line: one module per command, each registering itself.

A command module defines ``register(subparsers)`` that adds its parser and sets
``func`` to a handler ``(args) -> int`` (the exit code). User mistakes raise
:class:`~mskqp.errors.MskqpError` and end as one line on stderr with exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ..io.version import __version__
from ..errors import MskqpError

# the command modules, in the order of the help; each names its own command
COMMAND_MODULES = ("run", "batch", "bench", "compare_formulations", "plot", "cases", "show",
                   "export")
EXIT_FAILED_FRAMES = 1
EXIT_USAGE = 2


def build_parser(commands: tuple[str, ...] = COMMAND_MODULES) -> argparse.ArgumentParser:
    """The parser of ``mskqp`` with the commands of the modules ``commands``."""
    parser = argparse.ArgumentParser(
        prog="mskqp",
        description="Musculoskeletal inverse dynamics as a convex QP: muscle activations "
                    "and forces of a prescribed motion, every frame certified.")
    parser.add_argument("--version", action="version", version=f"mskqp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in commands:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--version"]:  # no command to build: printed without importing any
        build_parser(commands=()).parse_args(argv)
    from .bench import with_default_mode

    parser = build_parser()
    args = parser.parse_args(with_default_mode(argv))
    try:
        return int(args.func(args))
    except MskqpError as exc:
        print(f"mskqp: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("mskqp: interrupted", file=sys.stderr)
        return 130
