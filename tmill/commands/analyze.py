"""``tmill analyze RUN.h5``: the paper's statistics of one run (summary, JSON, CSV).

    tmill analyze RUN.h5 [--summary FILE.json] [--csv DIR] [--overwrite] [--by-species]
                         [--threshold 1000] [--alignment 0.85]
                         [--criterion collinear|printed|cross] [--linking mutual|maximal]
                         [--no-pressure-walls]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tmill.analysis.rule import CRITERIA, LINKINGS, PAPER_RULE, ChainRule


def add_chain_options(p: argparse.ArgumentParser) -> None:
    """The force-chain rule and frame selection options shared by analyze and figures."""
    rule = PAPER_RULE
    p.add_argument("--threshold", type=float, default=rule.threshold,
                   help=f"chain pressure threshold P in dyn (default {rule.threshold:g}, the "
                   "paper's)")
    p.add_argument("--alignment", type=float, default=rule.alignment,
                   help=f"alignment a of chain triples (default {rule.alignment:g})")
    p.add_argument("--criterion", choices=CRITERIA, default=rule.criterion,
                   help=f"collinear: u_ki.u_kj <= -a; printed: |u_ki.u_kj| < a, the paper's "
                   f"literal inequality; cross: |u_ki x u_kj| < a (default {rule.criterion})")
    p.add_argument("--linking", choices=LINKINGS, default=rule.linking,
                   help="mutual: a bond is a mutual link of two strong grains; maximal: strong "
                   "contacts become bonds strongest first while the rule allows (default "
                   f"{rule.linking})")
    p.add_argument("--pressure-walls", action=argparse.BooleanOptionalAction, default=True,
                   help="P_i with the grains' wall contacts (default) or, with "
                   "--no-pressure-walls, without them")
    p.add_argument("--start", type=int, default=0, help="first frame to analyse (default 0)")
    p.add_argument("--stride", type=int, default=1, help="analyse every n-th frame (default 1)")


def chain_rule(args: argparse.Namespace) -> ChainRule:
    """The rule the options of :func:`add_chain_options` give; a bad value is one line."""
    from tmill.errors import TmillError

    try:
        return ChainRule(args.threshold, args.alignment, args.criterion, args.linking)
    except ValueError as exc:
        raise TmillError(f"--alignment {args.alignment:g}: {exc}") from None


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
    p.add_argument("--by-species", action="store_true",
                   help="also split pressures, chain membership and maps by species (the "
                   "summary's 'species'; with --csv also species.csv and species_maps.csv; a "
                   "run of one material is one species, 'grains')")
    add_chain_options(p)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from tmill.analysis.species import SPECIES_CSV_NAMES
    from tmill.analysis.statistics import RunStatistics
    from tmill.analysis.summary import CSV_NAMES, format_summary, refuse_existing, write_json

    summary_path = Path(args.summary) if args.summary else None
    # Refuse before the (possibly long) analysis, not after it.
    if not args.overwrite:
        refuse_existing([summary_path] if summary_path is not None else [])
        names = CSV_NAMES + (SPECIES_CSV_NAMES if args.by_species else ())
        refuse_existing([Path(args.csv) / name for name in names] if args.csv else [])
    rule = chain_rule(args)
    stats = RunStatistics(rule.threshold, rule.alignment, rule.criterion, start=args.start,
                          stride=args.stride, by_species=args.by_species, linking=rule.linking,
                          pressure_walls=args.pressure_walls)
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
