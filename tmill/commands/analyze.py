"""``tmill analyze RUN.h5``: the paper's statistics of one run (summary, JSON, CSV).

    tmill analyze RUN.h5 [--summary FILE.json] [--csv DIR] [--overwrite] [--by-species]
                         [--threshold 1000] [--alignment 0.85]
                         [--criterion collinear|printed|cross] [--linking mutual|maximal]
                         [--no-pressure-walls] [--weibull-sigma0 S] [--weibull-m M]
                         [--impact-e50 E] [--surface-depth CM] [--impact-threshold ERG]

The summary includes the expected breakage rates (stress in and out of force chains; impacts and
the collision-energy spectrum when the run recorded collisions): docs/comminution.md; and the
charge shape (toe, shoulder, angle of repose, bed expansion, grains in flight and where they
land): docs/analysis.md, "Charge shape"; for a drum that recorded wear or collisions, the liner
wear and impacts per shell sector and lifter face: docs/analysis.md, "Liner wear and impacts";
for a run whose grains break ([breakage]), the grinding kinetics (size distribution, S_i, B_ij):
tmill/analysis/grinding.py.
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


def add_breakage_options(p: argparse.ArgumentParser) -> None:
    """The breakage models' main parameters (docs/comminution.md), shared by analyze, figures."""
    from tmill.analysis import breakage_defaults as d

    p.add_argument("--weibull-sigma0", type=float, default=None, metavar="DYN_CM2",
                   help=f"Weibull scale stress σ0 in dyn/cm² (default {d.SIGMA0:g})")
    p.add_argument("--weibull-m", type=float, default=None, metavar="M",
                   help=f"Weibull modulus m (default {d.MODULUS:g})")
    p.add_argument("--impact-e50", type=float, default=None, metavar="ERG_G",
                   help=f"median specific fracture energy E50 of a grain of d0 = 0.16 cm, erg/g "
                   f"(default tied to σ0: {d.E50:.3g} × (σ0/{d.SIGMA0:g})²)")
    p.add_argument("--surface-depth", type=float, default=None, metavar="CM",
                   help="near-surface layer: contact points within this distance (cm) of the "
                   "drum's open space (default 2 R_max)")


def comminution(args: argparse.Namespace):
    """A :class:`~tmill.analysis.comminution.Comminution` of the :func:`add_breakage_options`."""
    from tmill.analysis.comminution import (
        Comminution,
        ComminutionOptions,
        breakage_models,
    )
    from tmill.analysis.surface import SurfaceRule
    from tmill.errors import TmillError

    try:
        stress, impact = breakage_models(args.weibull_sigma0, args.weibull_m, args.impact_e50)
        surface = SurfaceRule(depth=args.surface_depth)
    except ValueError as exc:
        raise TmillError(f"breakage options: {exc}") from None
    for name, v in (("--weibull-sigma0", stress.sigma0), ("--weibull-m", stress.modulus),
                    ("--impact-e50", 2.0 * impact.e_inf)):
        if not v > 0.0:
            raise TmillError(f"{name} {v:g}: must be > 0")
    return Comminution(ComminutionOptions(stress=stress, impact=impact, surface=surface))


def add_wear_options(p: argparse.ArgumentParser) -> None:
    """The liner-wear analysis's threshold (docs/analysis.md), shared by analyze and figures."""
    p.add_argument("--impact-threshold", type=float, default=None, metavar="ERG",
                   help="count the liner impacts with ½ m v_n² above this energy in erg "
                   "(default: the 90th percentile of the run's liner impact energies)")


def liner_wear(args: argparse.Namespace):
    """A :class:`~tmill.analysis.wear.LinerWear` of the :func:`add_wear_options`: silent on a run
    without wear or collisions, unless a threshold was asked for."""
    from tmill.analysis.wear import LinerWear, WearOptions
    from tmill.errors import TmillError

    try:
        options = WearOptions(threshold=args.impact_threshold,
                              required=args.impact_threshold is not None)
    except ValueError as exc:
        raise TmillError(f"--impact-threshold: {exc}") from None
    return LinerWear(options)


def grinding_analysis():
    """A :class:`~tmill.analysis.grinding.GrindingAnalysis`, silent on a run whose grains do not
    break (its summary and figures are then unchanged)."""
    from tmill.analysis.grinding import grinding_accumulator

    return grinding_accumulator()


def chain_rule(args: argparse.Namespace) -> ChainRule:
    """The rule the options of :func:`add_chain_options` give; a bad value is one line."""
    from tmill.errors import TmillError

    try:
        return ChainRule(args.threshold, args.alignment, args.criterion, args.linking)
    except ValueError as exc:
        raise TmillError(f"--alignment {args.alignment:g}: {exc}") from None


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "analyze", help="force-chain statistics, maps, torque, power and charge shape of a run",
        description="Analyse a run file as in Buchholtz & Poeschel 1997: force chains, chain "
        "length statistics, pressure maps, stress maximum, torque balance and power draw; "
        "the charge shape (toe, shoulder, angle of repose, expansion, cataracting grains); "
        "expected breakage rates (Weibull stress, impact) and collision-energy spectra; liner "
        "wear and impacts per shell sector and lifter face.",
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
    add_breakage_options(p)
    add_wear_options(p)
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
                          pressure_walls=args.pressure_walls,
                          extra=[comminution(args), liner_wear(args),
                                 grinding_analysis()])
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
