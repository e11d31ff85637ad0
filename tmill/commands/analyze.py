"""``tmill analyze RUN.h5``: the paper's statistics of one run (summary, JSON, CSV).

    tmill analyze RUN.h5 [--summary FILE.json] [--csv DIR] [--overwrite]
                         [--threshold 1000] [--alignment 0.85] [--criterion collinear|printed]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_chain_options(p: argparse.ArgumentParser) -> None:
    """The force-chain rule and frame selection options shared by analyze, figures and paper."""
    p.add_argument("--threshold", type=float, default=1000.0,
                   help="chain pressure threshold P in dyn (default 1000, the paper's)")
    p.add_argument("--alignment", type=float, default=0.85,
                   help="alignment a of chain triples (default 0.85)")
    p.add_argument("--criterion", choices=("collinear", "printed"), default="collinear",
                   help="collinear: u_ki.u_kj <= -a (default); printed: |u_ki.u_kj| < a, the "
                   "paper's literal inequality")
    p.add_argument("--start", type=int, default=0, help="first frame to analyse (default 0)")
    p.add_argument("--stride", type=int, default=1, help="analyse every n-th frame (default 1)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "analyze", help="force-chain statistics, maps, torque and power of a run",
        description="Analyse a run file as in Buchholtz & Poeschel 1997: force chains, chain "
        "length statistics, pressure maps, stress maximum, torque balance and power draw.",
    )
    p.add_argument("run", metavar="RUN.h5", help="run file written by 'tmill run'")
    p.add_argument("--summary", metavar="FILE.json", help="write the summary as JSON")
    p.add_argument("--csv", metavar="DIR", help="write tables (per frame, per length, per chain, "
                   "ratio histogram, maps) as CSV files into DIR")
    p.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    p.add_argument("--quiet", action="store_true", help="do not print the summary")
    add_chain_options(p)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from tmill.analysis.statistics import RunStatistics, format_summary, write_json
    from tmill.errors import OutputError

    summary_path = Path(args.summary) if args.summary else None
    # Refuse before the (possibly long) analysis, not after it.
    if summary_path is not None and summary_path.exists() and not args.overwrite:
        raise OutputError(f"{summary_path}: already exists; pass --overwrite to replace it")
    if args.csv and not args.overwrite:
        for name in ("per_frame.csv", "chain_lengths.csv", "chains.csv", "pressure_ratio.csv",
                     "maps.csv"):
            if (Path(args.csv) / name).exists():
                raise OutputError(f"{Path(args.csv) / name}: already exists; pass --overwrite "
                                  "to replace it")
    stats = RunStatistics(threshold=args.threshold, alignment=args.alignment,
                          criterion=args.criterion, start=args.start, stride=args.stride)
    stats.compute(args.run)
    summary = stats.summary()
    if stats.truncated:
        print(f"tmill analyze: note: {args.run} is truncated (the run did not finish); "
              f"analysed its {stats.frames_in_file} committed frames", file=sys.stderr)
    if summary_path is not None:
        write_json(summary_path, summary, overwrite=args.overwrite)
    if args.csv:
        stats.write_csv(args.csv, overwrite=args.overwrite)
    if not args.quiet:
        print(format_summary(summary))
    return 0
