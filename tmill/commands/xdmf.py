"""``tmill xdmf RUN.h5``: write the XDMF sidecar RUN.xdmf so ParaView opens the run directly.

    tmill xdmf RUN.h5 [--overwrite] [--no-chains]

Writes RUN.xdmf next to the run (references into RUN.h5, no data copied) and, when the run
recorded contacts, RUN.chains.h5 with the force-chain label of every grain in every frame (the
paper's rule, computed here and handed to the writer).
"""

from __future__ import annotations

import argparse
import os
from typing import TYPE_CHECKING

from tmill.analysis.rule import PAPER_RULE, ChainRule

if TYPE_CHECKING:  # pragma: no cover
    from tmill.io.xdmf import ChainLabels


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "xdmf", help="write RUN.xdmf beside a run file so ParaView can open it",
        description="Write an XDMF sidecar RUN.xdmf beside RUN.h5: one polyvertex grid per "
        "committed frame with positions, radius, pressure, omega and the force-chain label "
        "(computed into RUN.chains.h5). Open RUN.xdmf in ParaView.",
    )
    p.add_argument("run", metavar="RUN.h5", help="run file written by 'tmill run'")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing RUN.xdmf / RUN.chains.h5")
    p.add_argument("--no-chains", action="store_true",
                   help="do not compute force-chain labels (no RUN.chains.h5)")
    p.set_defaults(func=main)


def chain_labels(run: str | os.PathLike, rule: ChainRule = PAPER_RULE) -> ChainLabels | None:
    """The chain label of every grain in every committed frame of ``run`` by ``rule``, with the
    rule as attributes; None when the run recorded no contacts or no frame. A run with breakage
    gets (F, W) labels, W the most grains of a frame: frame k's in its first columns, −1 after."""
    import numpy as np

    from tmill.analysis.chains import ForceChains
    from tmill.io.runfile import RunFile
    from tmill.io.xdmf import ChainLabels

    fc = ForceChains.of(rule)
    with RunFile(run) as rf:
        if not rf.has_contacts or rf.n_frames == 0:
            return None
        width = int(rf.series("n_grains").max(initial=0)) if rf.variable else rf.n
        labels = np.full((rf.n_frames, width), -1, dtype=np.int32)
        for k, frame in enumerate(rf.frames()):
            labels[k, : frame.n] = fc.compute_frame(frame).labels
    attrs = {"description": "force-chain label per frame and grain (0 = longest chain, "
             "-1 = none); tmill.analysis.ForceChains", **rule.as_dict()}
    return ChainLabels(labels, attrs)


def main(args: argparse.Namespace) -> int:
    from tmill.io.runfile import RunFile
    from tmill.io.xdmf import chains_path, check_targets, write_xdmf

    want = not args.no_chains
    check_targets(args.run, overwrite=args.overwrite, chains=want)  # before the labelling
    labels = chain_labels(args.run) if want else None
    out = write_xdmf(args.run, overwrite=args.overwrite, chains=labels)
    with RunFile(args.run) as rf:
        frames = rf.n_frames
    extra = ""
    if want and chains_path(args.run).exists():
        extra = f" and {chains_path(args.run)}"
    print(f"wrote {out}{extra}: {frames} frames; open {out} in ParaView")
    return 0
