"""``tmill xdmf RUN.h5``: write the XDMF sidecar RUN.xdmf so ParaView opens the run directly.

    tmill xdmf RUN.h5 [--overwrite] [--no-chains]

Writes RUN.xdmf next to the run (references into RUN.h5, no data copied) and, when the run
recorded contacts, RUN.chains.h5 with the force-chain label of every grain in every frame.
"""

from __future__ import annotations

import argparse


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


def main(args: argparse.Namespace) -> int:
    from tmill.io.runfile import RunFile
    from tmill.io.xdmf import chains_path, write_xdmf

    out = write_xdmf(args.run, overwrite=args.overwrite, chains=not args.no_chains)
    with RunFile(args.run) as rf:
        frames = rf.n_frames
    extra = ""
    if not args.no_chains and chains_path(args.run).exists():
        extra = f" and {chains_path(args.run)}"
    print(f"wrote {out}{extra}: {frames} frames; open {out} in ParaView")
    return 0
