"""A custom mini study with the Python API: one scene at three drum speeds, run and analysed.

    python examples/custom_study.py OUT_DIR [--scene scenes/tests/small-mill.toml]

For each Ω the scene is loaded with an override (the same dotted keys as ``tmill run --set``),
run into OUT_DIR/omega-<Ω>.h5 with :func:`tmill.runner.execute`, and analysed with
:class:`tmill.analysis.statistics.RunStatistics`; a table of the results goes to stdout and to
OUT_DIR/results.csv. On the small test drum (120 grains) the whole study takes about 10–20 s.
For real studies (grids, replicas, a Dask cluster, resume) use study files and ``tmill sweep``
(docs/studies.md).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from tmill.analysis.statistics import RunStatistics
from tmill.runner import execute
from tmill.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]
OMEGAS = (2.0, 10.0, 19.0)  # rad/s: the paper's three regimes, here in a small drum


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="output directory (created if needed)")
    ap.add_argument("--scene", type=Path, default=ROOT / "scenes/tests/small-mill.toml")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    rows = []
    for omega in OMEGAS:
        scene = load_scene(args.scene, overrides={"mill.omega": omega})
        out = args.out / f"omega-{omega:g}.h5"
        report = execute(scene, out, overwrite=True, progress=False)
        s = RunStatistics().compute(out).summary()
        rows.append({
            "omega": omega,
            "frames": report.frames,
            "us_per_step": round(report.us_per_step, 1),
            "com_angle_deg": round(s["com_angle_deg"], 2),
            "chains_per_frame": round(s["chains_per_frame"], 2),
            "chain_length_max": s["chain_length_max"],
            "power_draw_W": s["power_draw_W"],
        })
    with open(args.out / "results.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(" | ".join(rows[0]))
    for r in rows:
        print(" | ".join(f"{v:.3g}" if isinstance(v, float) else str(v) for v in r.values()))
    print(f"wrote {args.out / 'results.csv'} and {len(rows)} run files")


if __name__ == "__main__":
    main()
