"""The ``mskqp`` command line: one module per command, each registering itself.

A command module defines ``register(subparsers)`` that adds its parser and sets
``func`` to a handler ``(args) -> int`` (the exit code). User mistakes raise
:class:`~mskqp.errors.MskqpError` and end as one line on stderr with exit code 2;
so do the command-line mistakes argparse finds (an unknown option, a bad choice).
"""

from __future__ import annotations

import argparse
import difflib
import gc
import importlib
import re
import sys
from typing import NoReturn

from ..io.version import __version__
from ..errors import MskqpError, one_line

# the command modules, in the order of the help; each names its own command
COMMAND_MODULES = ("run", "batch", "bench", "compare_formulations", "plot", "cases", "show",
                   "export")
EXIT_FAILED_FRAMES = 1
EXIT_USAGE = 2
# argparse's words for a bad choice (Python 3.11: choices quoted; later versions: bare)
_CHOICE = re.compile(r"argument (?P<arg>.+?): invalid choice: '(?P<value>.*)' "
                     r"\(choose from (?P<choices>.*)\)$")


class UsageError(MskqpError):
    """A command line that argparse refuses: an unknown option, a bad choice, a missing
    argument."""


def _hint(word: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(word, choices, n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


class Parser(argparse.ArgumentParser):
    """argparse with its errors raised as :class:`UsageError` (one line, located at the
    command, with the closest choice suggested) instead of the usage block and exit."""

    def error(self, message: str) -> NoReturn:
        where = self.prog.removeprefix("mskqp").strip()
        m = _CHOICE.match(message)
        if m:
            choices = [c.strip().strip("'") for c in m["choices"].split(",")]
            message = (f"{m['arg']}: '{m['value']}' is not one of {', '.join(choices)}"
                       f"{_hint(m['value'], choices)}")
        else:
            message = message.removeprefix("argument ")
        see = f"see 'mskqp {where} --help'" if where else "see 'mskqp --help'"
        raise UsageError(f"{where + ': ' if where else ''}{message}; {see}")


def build_parser(commands: tuple[str, ...] = COMMAND_MODULES) -> argparse.ArgumentParser:
    """The parser of ``mskqp`` with the commands of the modules ``commands``."""
    parser = Parser(
        prog="mskqp",
        description="Musculoskeletal inverse dynamics as a convex QP: muscle activations "
                    "and forces of a prescribed motion, every frame certified.")
    parser.add_argument("--version", action="version", version=f"mskqp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in commands:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def _subcommand(parser: argparse.ArgumentParser, args: argparse.Namespace
                ) -> argparse.ArgumentParser:
    """The innermost (sub)parser that parsed ``args`` (``mskqp bench report``'s, say)."""
    while True:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        chosen = getattr(args, subs[0].dest, None) if subs else None
        if chosen not in (subs[0].choices if subs else {}):
            return parser
        parser = subs[0].choices[chosen]


def parse(parser: argparse.ArgumentParser, argv: list[str]) -> argparse.Namespace:
    """``argv`` parsed; an unknown option is refused naming the closest known one."""
    args, extra = parser.parse_known_args(argv)
    if extra:
        command = _subcommand(parser, args)
        options = [o for a in command._actions for o in a.option_strings]
        unknown = next((w for w in extra if w.startswith("-")), extra[0])
        hint = _hint(unknown.split("=", 1)[0], options) if unknown.startswith("-") else ""
        command.error(f"unrecognized argument{'s' if len(extra) > 1 else ''}: "
                      f"{' '.join(extra)}{hint}")
    return args


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--version"]:  # no command to build: printed without importing any
        build_parser(commands=()).parse_args(argv)
    from .bench import with_default_mode

    try:
        parser = build_parser()
        args = parse(parser, with_default_mode(argv))
        return int(args.func(args))
    except MskqpError as exc:
        print(f"mskqp: error: {one_line(str(exc))}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("mskqp: interrupted", file=sys.stderr)
        return 130


def console() -> int:
    """The ``mskqp`` program: :func:`main`, ending without the interpreter's last garbage
    collections (its exit code is returned for ``sys.exit``).

    Once a command has written everything, the objects of every imported module are
    moved out of the collector's reach (:func:`gc.freeze`): the collections the interpreter
    runs while it shuts down then skip them, and the system frees the memory at once
    (measured: 0.11–0.17 s of the exit of ``mskqp run all`` and 0.3–0.8 s of a batch's).
    Exit handlers and the flushing of open files run as before. Not done by :func:`main`,
    which a Python session (the tests) calls again and again."""
    code = main()
    gc.freeze()
    return code
