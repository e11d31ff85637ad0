"""A custom analysis of a run with the Python API: read frames, label force chains, go beyond
``tmill analyze``.

    python examples/custom_analysis.py OUT_DIR [--run RUN.h5]

Without ``--run`` it first runs the small test drum (scenes/tests/small-mill.toml, a few
seconds) into OUT_DIR/small-mill.h5. It then reads every committed frame with
:class:`tmill.io.RunFile`, labels the force chains with :class:`tmill.analysis.ForceChains` (the
paper's rule, ``PAPER_RULE``; docs/analysis.md) and computes two things the built-in analysis
does not report:

* the share of the total normal load carried by chain grains, frame by frame;
* how far the grains of the longest chain sit from the drum wall, and how straight it is (largest
  member-to-member distance over the summed bond lengths: 1 for a straight chain).

It writes OUT_DIR/chain_load.csv and OUT_DIR/chain_load.png (matplotlib, no display needed).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from tmill.analysis import PAPER_RULE, ForceChains
from tmill.io import RunFile

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="output directory (created if needed)")
    ap.add_argument("--run", type=Path, help="run file to analyse (default: run the small drum)")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    run = args.run
    if run is None:
        from tmill.runner import execute

        run = args.out / "small-mill.h5"
        execute(ROOT / "scenes/tests/small-mill.toml", run, overwrite=True, progress=False)

    fc = ForceChains.of(PAPER_RULE)
    rows = []
    with RunFile(run) as rf:
        if rf.truncated:
            print(f"note: {run} is truncated; using its {rf.n_frames} committed frames")
        half_d = 0.5 * rf.drum_diameter if rf.drum_diameter else np.nan
        for frame in rf.frames():
            fc.compute_frame(frame)
            in_chain = fc.labels >= 0
            load = frame.pressure.sum()
            share = frame.pressure[in_chain].sum() / load if load > 0 else 0.0
            wall_dist = straight = np.nan
            if fc.n_chains:
                longest = fc.members[0]  # label 0 is the longest chain
                r = np.hypot(*frame.position[longest].T)
                wall_dist = float(np.mean(half_d - r))
                bonds = fc.bonds[np.isin(fc.bonds, longest).all(axis=1)]
                p = frame.position
                path = np.linalg.norm(p[bonds[:, 0]] - p[bonds[:, 1]], axis=1).sum()
                span = np.max(np.linalg.norm(p[longest][:, None] - p[longest][None], axis=2))
                straight = float(span / path) if path > 0 else np.nan
            rows.append((frame.time, fc.n_chains, int(in_chain.sum()), share,
                         fc.lengths[0] if fc.n_chains else 0, wall_dist, straight))
    data = np.array(rows, dtype=float)
    header = ("time_s,chains,chain_grains,load_share,longest_L,longest_wall_dist_cm,"
              "longest_straightness")
    np.savetxt(args.out / "chain_load.csv", data, delimiter=",", header=header, comments="",
               fmt="%.6g")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2), constrained_layout=True)
    ax.plot(data[:, 0], data[:, 3], "o-")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("share of Σ P_i carried by chains")
    ax.set_ylim(0, 1)
    fig.savefig(args.out / "chain_load.png", dpi=120)
    print(f"{len(rows)} frames: chains carry {data[:, 3].mean():.1%} of the load on average "
          f"with {data[:, 2].mean() / rf.n:.1%} of the grains; longest chain L = "
          f"{int(data[:, 4].max())}")
    print(f"wrote {args.out / 'chain_load.csv'} and {args.out / 'chain_load.png'}")


if __name__ == "__main__":
    main()
