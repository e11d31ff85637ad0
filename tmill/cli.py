"""The ``tmill`` command: parse the arguments, call the library, map its errors to exit codes."""

from __future__ import annotations

import argparse
import importlib
import sys

from tmill import __version__
from tmill.commands import COMMANDS
from tmill.errors import TmillError
from tmill.progress import configure

DESCRIPTION = (
    "Simulate granular matter in rotating 2D ball mills (Taichi DEM, cgs units), analyse its "
    "force chains and render videos. Start with 'tmill run scenes/mill-omega10.toml' or "
    "reproduce Buchholtz & Pöschel (1997) with 'tmill paper'."
)
EPILOG = (
    "output: status messages and progress bars go to stderr, results to stdout; bars are drawn "
    "only when stderr is a terminal (--progress or TMILL_PROGRESS=1 forces them, --no-progress "
    "or TMILL_PROGRESS=0 turns them off). "
    "exit codes: 0 success; 2 bad input (one line naming the key or file and the fix); 3 the "
    "simulation blew up (the step, the grain and a smaller dt to try); 130 interrupted "
    "(a run continues with 'tmill run --resume RUN.h5'). 'tmill COMMAND --help' explains each "
    "command."
)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line and exit code 2, like every bad input
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


#: Sub-commands that also take the output options after their name (``tmill run -q ...``).
OUTPUT_COMMANDS = ("run", "paper", "sweep", "accuracy")


def _add_output_options(p: argparse.ArgumentParser, sub: bool) -> None:
    """-v, -q, --progress / --no-progress. On a sub-command they default to SUPPRESS, so that
    ``tmill -q run`` is not undone by the sub-command's defaults."""
    d = (lambda v: argparse.SUPPRESS) if sub else (lambda v: v)
    p.add_argument("-v", "--verbose", action="count", default=d(0),
                   help="also print debug messages")
    p.add_argument("-q", "--quiet", action="store_true", default=d(False),
                   help="only warnings and errors: no status messages, no progress bars")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--progress", dest="progress", action="store_true", default=d(None),
                   help="draw progress bars even when stderr is not a terminal "
                   "(also TMILL_PROGRESS=1)")
    g.add_argument("--no-progress", dest="progress", action="store_false", default=d(None),
                   help="never draw progress bars (also TMILL_PROGRESS=0)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="tmill", description=DESCRIPTION, epilog=EPILOG)
    parser.add_argument("--version", action="version", version=f"tmill {__version__}")
    _add_output_options(parser, sub=False)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        importlib.import_module(f"tmill.commands.{name}").register(sub)
    for name in OUTPUT_COMMANDS:
        _add_output_options(sub.choices[name], sub=True)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    if args.quiet and args.verbose:
        print(f"tmill {args.command}: error: -q/--quiet and -v/--verbose contradict each other; "
              "give one", file=sys.stderr)
        return 2
    configure(args.command, -1 if args.quiet else args.verbose, args.progress)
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
