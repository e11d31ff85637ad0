"""Command line: ``tmill <command> ...``. Thin: parse, call the library, map errors to exit codes.

Exit codes: 0 success; 2 bad input (one line on stderr, never a traceback); 3 the simulation blew
up (one line with step, grain and a suggested dt); 130 interrupted by Ctrl-C (resumable).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from tmill import __version__
from tmill.commands import COMMANDS
from tmill.errors import TmillError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line and exit code 2, like every bad input
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="tmill", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"tmill {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"tmill.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"tmill.commands.{name}":
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except TmillError as exc:
        print(f"tmill {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"tmill {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 1
