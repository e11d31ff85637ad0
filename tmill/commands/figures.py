"""``tmill figures RUN.h5 [RUN.h5 ...] --out DIR``: the paper's figures 1–6 as PNG and PDF.

With three runs (the paper's regimes) figs. 1–3 show them side by side and figs. 4, 5, 6 are the
maps of the first, second and third run, on shared colour scales. Also the breakage-rate maps of
each run (breakage_maps_<k>: stress in and out of chains; impact too when the run recorded
collisions) and, for runs with collisions, the cumulative collision frequency
(collision_frequency): docs/comminution.md. For each drum that recorded wear or collisions, the
liner wear and impacts per shell sector and lifter face (liner_wear_<k>): docs/analysis.md. For
each run whose grains break ([breakage]), the grinding curve, median size, S_i and B_ij
(grinding_<k>): tmill/analysis/grinding.py.
"""

from __future__ import annotations

import argparse
import sys

from tmill.commands.analyze import (
    add_breakage_options,
    add_chain_options,
    add_wear_options,
    chain_rule,
    comminution,
    grinding_analysis,
    liner_wear,
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "figures", help="draw the paper's figures (chain statistics, maps) from run files",
        description="Draw figs. 1-6 of Buchholtz & Poeschel 1997 from one or more run files "
        "(regimes side by side, shared colour scales), as PNG and PDF.",
    )
    p.add_argument("runs", metavar="RUN.h5", nargs="+", help="run files written by 'tmill run'")
    p.add_argument("--out", required=True, metavar="DIR", help="directory for the figures")
    p.add_argument("--formats", default="png,pdf",
                   help="comma-separated file formats (default png,pdf)")
    p.add_argument("--no-snapshots", action="store_true",
                   help="skip fig. 1 (matplotlib snapshots of each run's last frame)")
    p.add_argument("--overwrite", action="store_true", help="replace existing figures")
    add_chain_options(p)
    add_breakage_options(p)
    add_wear_options(p)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tmill.analysis.comminution_figures import (
        draw_comminution_figures,
        planned_comminution_outputs,
    )
    from tmill.analysis.figures import draw_figures, planned_outputs, regime_label
    from tmill.analysis.grinding_figures import draw_grinding_figures, planned_grinding_outputs
    from tmill.analysis.statistics import RunStatistics, open_run
    from tmill.analysis.wear_figures import draw_wear_figures, planned_wear_outputs
    from tmill.errors import OutputError, TmillError

    formats = tuple(f.strip().lower() for f in args.formats.split(",") if f.strip())
    bad = [f for f in formats if f not in ("png", "pdf", "svg")]
    if bad or not formats:
        raise TmillError(f"--formats {args.formats!r}: choose from png, pdf, svg (e.g. png,pdf)")
    out = Path(args.out)
    snapshots = not args.no_snapshots
    if not args.overwrite:  # refuse before the analysis, not after it
        with_events = any(_has_collisions(path) for path in args.runs)
        with_wear = [_has_collisions(path, wear=True) for path in args.runs]
        breaks = [_breaks(path) for path in args.runs]
        for name in (planned_outputs(len(args.runs), snapshots, formats)
                     + planned_comminution_outputs(len(args.runs), with_events, formats)
                     + planned_wear_outputs(with_wear, formats)
                     + planned_grinding_outputs(breaks, formats)):
            if (out / name).exists():
                raise OutputError(f"{out / name}: already exists; pass --overwrite to replace it")
    rule = chain_rule(args)
    stats_list, frames, breakage, wear, grind = [], [], [], [], []
    for path in args.runs:
        rf = open_run(path)
        try:
            breakage.append(comminution(args))
            wear.append(liner_wear(args))
            grind.append(grinding_analysis())
            st = RunStatistics(rule.threshold, rule.alignment, rule.criterion, start=args.start,
                               stride=args.stride, linking=rule.linking,
                               pressure_walls=args.pressure_walls,
                               extra=[breakage[-1], wear[-1], grind[-1]])
            st.compute(rf)
            if snapshots:
                frames.append(rf.frame(int(st.frame_index[-1])))
        finally:
            rf.close()
        if st.truncated:
            print(f"tmill figures: note: {path} is truncated (the run did not finish); using "
                  f"its {st.frames_in_file} committed frames", file=sys.stderr)
        stats_list.append(st)
    written = draw_figures(stats_list, out, frames=frames if snapshots else None,
                           overwrite=args.overwrite, formats=formats)
    written += draw_comminution_figures(
        [c.result for c in breakage], [regime_label(st) for st in stats_list], out,
        [st.drum_diameter for st in stats_list], overwrite=args.overwrite, formats=formats)
    written += draw_wear_figures([w.result for w in wear], [regime_label(st) for st in stats_list],
                                 out, overwrite=args.overwrite, formats=formats)
    written += draw_grinding_figures([g.result for g in grind],
                                     [regime_label(st) for st in stats_list], out,
                                     overwrite=args.overwrite, formats=formats)
    print(f"wrote {len(written)} files to {out}: "
          + ", ".join(sorted({p.stem for p in written}, key=_fig_order)))
    return 0


def _has_collisions(path: str, wear: bool = False) -> bool:
    """Whether ``path`` recorded collisions (with ``wear``: whether it has a liner-wear
    analysis, a drum with wear or collisions); False for what cannot be read: the analysis will
    say why."""
    from tmill.analysis.statistics import open_run
    from tmill.analysis.wear import wear_applies
    from tmill.errors import TmillError

    try:
        with open_run(path) as rf:
            return bool(wear_applies(rf) if wear else rf.has_collisions)
    except TmillError:
        return False


def _breaks(path: str) -> bool:
    """Whether the run at ``path`` is one whose grains break (it gets a grinding figure); False
    for what cannot be read: the analysis will say why."""
    from tmill.analysis.grinding import grinding_applies
    from tmill.analysis.statistics import open_run
    from tmill.errors import TmillError

    try:
        with open_run(path) as rf:
            return grinding_applies(rf)
    except TmillError:
        return False


def _fig_order(stem: str) -> tuple[int, str]:
    digits = stem[3:] if stem.startswith("fig") else ""
    return (int(digits), stem) if digits.isdigit() else (1000, stem)
