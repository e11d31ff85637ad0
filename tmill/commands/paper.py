"""``tmill paper [--out DIR] [--quick] [--variants]``: run the paper's three regimes, analyse
them, draw every figure, render snapshots and write report.md (each claim of the paper: holds /
does not hold); ``--variants`` also judges the claims under each of tmill's modelling choices.

The three runs go in parallel (``--jobs``), a progress bar each on a terminal; status messages
through the ``tmill`` logger (``-q`` / ``-v``)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "paper", help="reproduce Buchholtz & Poeschel 1997: runs, figures, claim-by-claim report",
        description="Run scenes/mill-omega02, -omega10 and -omega19, analyse them, draw figs. "
        "1-6, render snapshots and write DIR/report.md with each claim of the paper marked "
        "holds / does not hold and the numbers behind it.",
    )
    p.add_argument("--out", default="out/paper", metavar="DIR",
                   help="output directory (default out/paper)")
    p.add_argument("--quick", action="store_true",
                   help="very short runs (a smoke test of about a minute; not the paper's "
                   "steady state)")
    p.add_argument("--reuse", action="store_true",
                   help="analyse existing complete run files in DIR/runs instead of running again")
    p.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    p.add_argument("--no-render", action="store_true", help="skip the renderer snapshots")
    p.add_argument("--threads", type=int, default=None, help="CPU threads for Taichi")
    p.add_argument("--scenes", metavar="DIR", default=None,
                   help="directory holding the paper scenes (default ./scenes)")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="simulations at a time, each in its own process (default: one per core, "
                   "at most 3); the run files are the same for every N")
    p.add_argument("--variants", action="store_true",
                   help="also judge the claims under each of tmill's modelling choices (P_i "
                   "with or without the walls, the chain rule's readings, disc or sphere "
                   "masses: three more runs) into DIR/variants.md and the report")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from tmill.reproduce.paper import run_paper

    report = run_paper(
        out=args.out, quick=args.quick, overwrite=args.overwrite, reuse=args.reuse,
        threads=args.threads, render=not args.no_render, scenes_dir=args.scenes,
        progress=None, jobs=args.jobs, variants=args.variants,
    )
    print(report.read_text())
    return 0
