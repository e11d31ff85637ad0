"""The ``tmill`` command: parse the arguments, call the library, map its errors to exit codes."""

from __future__ import annotations

import argparse
import importlib
import sys

from tmill import __version__
from tmill.commands import COMMANDS
from tmill.errors import TmillError

DESCRIPTION = (
    "Simulate granular matter in rotating 2D ball mills (Taichi DEM, cgs units), analyse its "
    "force chains and render videos. Start with 'tmill run scenes/mill-omega10.toml' or "
    "reproduce Buchholtz & Pöschel (1997) with 'tmill paper'."
)
EPILOG = (
    "exit codes: 0 success; 2 bad input (one line naming the key or file and the fix); 3 the "
    "simulation blew up (the step, the grain and a smaller dt to try); 130 interrupted "
    "(a run continues with 'tmill run --resume RUN.h5'). 'tmill COMMAND --help' explains each "
    "command."
)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line and exit code 2, like every bad input
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="tmill", description=DESCRIPTION, epilog=EPILOG)
    parser.add_argument("--version", action="version", version=f"tmill {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        importlib.import_module(f"tmill.commands.{name}").register(sub)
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
