"""The paper's drums run whole in tmill and in LAMMPS with the same protocol; their statistics.

    python benchmarks/lammps_paper.py [--scenes mill-omega10,mill-omega19] [--seeds 1997]
                                      [--set KEY=VALUE ...] [--measure-time S] [--paper-law]
                                      [--keep DIR] [--json FILE]

Each scene (default: the Ω = 10 and 19 rad/s regimes) is loaded with the acceptance contact law
(:data:`ACCEPTANCE`: LAMMPS ``gran/hooke/history`` with k_t = 2/7 Y, γ_T = 400 1/s, μ = 0.5,
dt = 5 µs; ``--paper-law`` keeps the paper's haff_werner instead, LAMMPS ``gran/hooke``) plus any
``--set``, and run from the same initial grains (the scene's random insertion, at rest) through
its schedule: settle with the drum at rest, spin up, then measure, one frame every
``run.frame_interval``. tmill runs in this process (one thread), LAMMPS (the deck of
``tmill export lammps``, one core) beside it at the same time
(:mod:`tmill.bench.lammps_protocol`). Every frame of both codes is measured by the same numpy
code (:func:`tmill.bench.lammps.grain_pressure`), from positions, velocities and spins:
P_i = Σ F_N over the grain's contacts, its mean over grain-frames, the fractions of grain-frames
above 1000 and 3000 dyn, the centre-of-mass angle atan2(⟨x⟩, −⟨y⟩) and the kinetic energy
(translation and rotation). ± is the standard error: from 10 block means of the frame series
for one seed; with several ``--seeds`` the larger of that (combined) and the seed-to-seed
spread.

``--measure-time`` shortens the measurement (seconds; the settle and spin-up stay as the scene
says). Units: cgs (dyn, erg, cm); angles in degrees. LAMMPS must be installed; the script
installs nothing and exits 2 without it.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

from tmill.bench import lammps as lx
from tmill.bench import lammps_protocol as lp
from tmill.errors import TmillError

#: The acceptance law: LAMMPS gran/hooke/history with the paper's normal law (Y = 8e6 g/s²,
#: γ_N = 800 1/s), k_t = 2/7 Y, a tangential dashpot γ_T = 400 1/s and μ = 0.5, at dt = 5 µs.
ACCEPTANCE = {"contact.model": "hooke_history", "contact.stiffness_t": 2.0 / 7.0 * 8.0e6,
              "contact.gamma_t": 400.0, "contact.mu": 0.5, "integrator.dt": 5.0e-6}
NAMES = {"pressure_mean": "mean pressure ⟨P_i⟩ (dyn)", "above_1000": "P_i > 1000 dyn (%)",
         "above_3000": "P_i > 3000 dyn (%)", "com_angle_deg": "centre-of-mass angle (°)",
         "kinetic_energy": "kinetic energy (erg)"}


def load(name: str, seed: int, overrides: dict, measure_time: float | None):
    from tmill.paths import scene_path
    from tmill.scene import load_scene

    ov = {**overrides, "grains.seed": seed}
    if measure_time is not None:
        ov["run.measure_time"] = measure_time
    return load_scene(scene_path(name), overrides=ov)


def one(name: str, seed: int, args, lmp: str, work: Path) -> dict:
    """Both codes on one scene and seed (:func:`tmill.bench.lammps_protocol.side_by_side`)."""
    scene = load(name, seed, args.scene_overrides, args.measure_time)
    where = work / f"{name}-s{seed}"
    print(f"  {name}, seed {seed}: {scene.schedule.total_steps} steps in each code ...",
          file=sys.stderr, flush=True)
    both = lp.side_by_side(scene, where, lmp)
    return {"scene": name, "seed": seed, "frames": len(both.steps), "seconds": both.seconds,
            "tmill": lp.statistics(both.tmill), "lammps": lp.statistics(both.lammps),
            "steps": scene.schedule.total_steps}


def combine(runs: list[dict]) -> dict[str, dict]:
    """Per quantity: each code's (mean, standard error) over the runs (the error of the mean from
    the runs' block errors, or from the seed-to-seed spread where that is larger), the difference
    LAMMPS − tmill and it in σ."""
    out = {}
    for q in lp.QUANTITIES:
        row = {}
        for who in ("tmill", "lammps"):
            vals = np.array([r[who][q][0] for r in runs])
            blocks = math.sqrt(sum(r[who][q][1] ** 2 for r in runs)) / len(runs)
            # few seeds estimate their spread poorly: take the larger of the two errors
            spread = float(np.std(vals, ddof=1) / math.sqrt(len(vals))) if len(runs) > 1 else 0.0
            row[who] = (float(vals.mean()), max(blocks, spread))
        (a, sa), (b, sb) = row["tmill"], row["lammps"]
        sigma = math.hypot(sa, sb)
        row["diff"] = b - a
        row["rel_diff"] = (b - a) / abs(a) if a else math.nan
        row["diff_sigma"] = (b - a) / sigma if sigma > 0 else math.nan
        out[q] = row
    return out


def print_table(name: str, runs: list[dict], table: dict) -> None:
    r0 = runs[0]
    seeds = ", ".join(str(r["seed"]) for r in runs)
    how = ("block standard errors" if len(runs) == 1
           else "standard errors, the larger of block and seed-spread estimates")
    print(f"\n{name}: seeds {seeds}; {r0['frames']} frames each, {r0['steps']} steps; ± {how}")
    secs = {w: sum(r["seconds"][w] for r in runs) for w in ("tmill", "lammps")}
    print(f"  wall time: tmill {secs['tmill']:.0f} s, LAMMPS {secs['lammps']:.0f} s (side by side)")
    for q in lp.QUANTITIES:
        row = table[q]
        (a, sa), (b, sb) = row["tmill"], row["lammps"]
        print(f"  {NAMES[q]:30s} tmill {a:10.4g} ± {sa:<8.2g} LAMMPS {b:10.4g} ± {sb:<8.2g} "
              f"diff {100 * row['rel_diff']:+6.1f}% ({row['diff_sigma']:+.1f} σ)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="mill-omega10,mill-omega19",
                    help="shipped scene names or files, comma-separated")
    ap.add_argument("--seeds", default="1997", help="grains.seed values, comma-separated")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="change a scene key on top of the acceptance law (repeatable)")
    ap.add_argument("--paper-law", action="store_true",
                    help="keep the scene's own contact law instead of the acceptance one")
    ap.add_argument("--measure-time", type=float, default=None, metavar="S",
                    help="measure this many seconds (default: the scene's run.measure_time)")
    ap.add_argument("--keep", metavar="DIR", help="keep the LAMMPS decks and dumps in DIR")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = ap.parse_args()
    lmp = lx.find_lmp()
    if lmp is None:
        print(f"lammps_paper: {lx.INSTALL_HINT}", file=sys.stderr)
        return 2
    from tmill.scene import parse_override

    try:
        try:
            seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
        except ValueError:
            raise TmillError(f"--seeds {args.seeds!r}: give integers, e.g. 1997,1,2") from None
        if not seeds:
            raise TmillError("--seeds: give at least one seed, e.g. 1997")
        extra = dict(parse_override(o) for o in args.overrides)
        args.scene_overrides = {**({} if args.paper_law else ACCEPTANCE), **extra}
        if args.measure_time is not None and not args.measure_time > 0:
            raise TmillError("--measure-time must be > 0 (seconds)")
    except TmillError as exc:
        print(f"lammps_paper: {exc}", file=sys.stderr)
        return 2
    when = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    law = ", ".join(f"{k}={v:.10g}" if isinstance(v, float) else f"{k}={v}"
                    for k, v in args.scene_overrides.items()) or "the scenes' own"
    print(f"tmill vs LAMMPS, the paper's protocol; {when}\nscene keys: {law}\n"
          f"{lx.lammps_info(lmp)['version']} ({lmp}, 1 core); tmill 1 thread")
    tmp = tempfile.TemporaryDirectory(prefix="tmill-paper-")
    work = Path(args.keep) if args.keep else Path(tmp.name)
    out = {"date": when, "overrides": args.scene_overrides, "scenes": {}}
    try:
        for name in [s.strip() for s in args.scenes.split(",") if s.strip()]:
            runs = [one(name, seed, args, lmp, work) for seed in seeds]
            table = combine(runs)
            print_table(name, runs, table)
            out["scenes"][name] = {"runs": runs, "combined": table}
    except TmillError as exc:
        print(f"lammps_paper: {exc}", file=sys.stderr)
        return 2
    finally:
        tmp.cleanup()
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
