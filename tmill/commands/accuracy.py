"""Error against cost of Gear5 (c₀ = 3/16, 3/20) and velocity Verlet.

Writes DIR/accuracy.md, DIR/results.json and log–log plots of error against cost (wall time per
simulated second and per step of the 800-grain drum) over time steps from ~t_c/11 to t_c/220:
head-on and oblique impacts, the incline, a conservative gas, the drum's paper statistics and its
energy ledger; and the history contact laws' e_n, t_c and ε_t against dt. The full study
takes about half an hour on two cores; --quick is a < 1 minute smoke test of every part;
--only history reruns the history laws alone into an existing study.
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path
from typing import Any


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("accuracy",
                       help="how accurate each integrator and time step is, and what it costs",
                       description=__doc__)
    p.add_argument("--out", default="accuracy", metavar="DIR",
                   help="directory for accuracy.md, results.json and the plots "
                   "(default ./accuracy)")
    p.add_argument("--quick", action="store_true",
                   help="a small smoke version of every part (< 60 s); no recommendation")
    p.add_argument("--replot", action="store_true",
                   help="only rewrite accuracy.md and the plots from DIR/results.json")
    p.add_argument("--only", choices=["history"], default=None,
                   help="run only this part and add it to DIR/results.json, keeping the "
                   "other parts as they were measured, then rewrite the report (history: the "
                   "history contact laws, a few minutes)")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="drum runs at a time, each in its own process, after the cost was timed "
                   "alone (default: one per core for the full study; 1 with --quick, whose "
                   "drum runs' timings are its cost)")
    p.set_defaults(func=main)


def _read_results(out: Path, what: str) -> Any:
    """The typed results of DIR/results.json, or a one-line error (``what``: "replot", ...)."""
    import json

    from tmill.bench import accuracy
    from tmill.errors import TmillError

    src = out / "results.json"
    try:
        res = json.loads(src.read_text())
    except FileNotFoundError:
        raise TmillError(f"{src}: no results to {what}; run 'tmill accuracy --out {out}' "
                         "first") from None
    except ValueError as exc:
        raise TmillError(f"{src}: not valid JSON ({exc})") from None
    try:
        return accuracy.Results.from_json(res)
    except (KeyError, TypeError, AttributeError) as exc:
        raise TmillError(f"{src}: not the results of 'tmill accuracy' ({exc!r} missing or "
                         "unexpected)") from None


def main(args: argparse.Namespace) -> int:
    from tmill.errors import OutputError, TmillError

    if args.jobs is not None and args.jobs < 1:
        raise TmillError("--jobs: must be at least 1")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a directory; choose another --out")
    if not out.parent.exists():
        raise OutputError(f"{out}: directory {out.parent} does not exist; create it first")
    from tmill.bench import accuracy

    if args.replot or args.only:
        if args.only and args.quick:
            raise TmillError("--only adds a part to a study's results; leave out --quick")
        results = _read_results(out, "replot" if args.replot else f"add {args.only} to")
        if args.replot:
            path = accuracy.write_report(out, results)
        else:
            command = f"tmill accuracy --only {args.only} --out {shlex.quote(str(out))}"
            accuracy.run_history_only(out, results, command=command)
            path = out / "accuracy.md"
        print(f"wrote {path}")
        return 0
    command = ("tmill accuracy" + (" --quick" if args.quick else "")
               + (f" --jobs {args.jobs}" if args.jobs else "")
               + f" --out {shlex.quote(str(out))}")
    accuracy.run_study(out, quick=args.quick, command=command, jobs=args.jobs)
    print(f"wrote {out / 'accuracy.md'}")
    return 0
