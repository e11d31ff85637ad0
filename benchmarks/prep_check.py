"""Is the quick preparation of ``tmill bench`` a sound steady state? Against the full one.

    python benchmarks/prep_check.py [--sizes 800,12800] [--samples 200] [--threads 2]
                                    [--omega] [--arch cpu] [--preps full,quick] [--json F]
    python benchmarks/prep_check.py --compare A.json B.json   (the same statistics, two runs)

For each N both preparations of the bench drum (at the paper's Froude number unless
``--omega``) are made afresh (not cached, unless ``--cache``), then each state is run on for
``--samples`` samples spaced 0.01 s × √(D/8 cm) (the same fraction of a turn at every size):
the centre-of-mass angle atan2(x_cm, −y_cm) (degrees, towards +x) at each sample, the drum's
torque on the grains averaged over blocks of 5 samples, the contacts per grain at the end.
Printed: means ± block standard errors (10 blocks) over the whole window and over its second
half, the difference in combined standard errors, and each preparation's wall time.
``--compare`` puts two such JSON files side by side (e.g. the same preparation on a GPU and on
the CPU, benchmarks/gpu.sh) and exits 1 if a statistic differs by more than 3 combined standard
errors.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import sys
import time

import numpy as np

from tmill.bench import prepare, speed


def block(a, blocks: int = 10) -> tuple[float, float]:
    means = [b.mean() for b in np.array_split(np.asarray(a, float), blocks) if len(b)]
    return float(np.mean(means)), float(np.std(means, ddof=1) / math.sqrt(len(means)))


def trace(n: int, prep: str, samples: int, threads: int | None, scaling: str,
          arch: str = "cpu", use_cache: bool = False) -> dict:
    t0 = time.perf_counter()
    sim, prep_s = speed.prepared(n, arch=arch, threads=threads, scaling=scaling, prep=prep,
                                 use_cache=use_cache,
                                 log=lambda m: print("  " + m, file=sys.stderr, flush=True))
    sc = sim.scene
    every = max(1, int(round(0.01 * math.sqrt(sc.mill.diameter / speed.D0) / sc.dt)))
    m = sc.mass
    ang, torque = [], []
    sim.steps_per_call = every
    sim.reset_torque_average()
    for k in range(samples):
        sim.run(steps=every)
        x, _ = sim.kinematics()
        ang.append(prepare.com_angle_deg(x, m))
        if k % 5 == 4:
            torque.append(sim.frame().wall_torque)
            sim.reset_torque_average()
    contacts = len(sim.contacts()) / n
    sim.close()
    half = len(ang) // 2
    return {"n": n, "prep": prep, "arch": arch, "diameter": sc.mill.diameter,
            "omega": sc.mill.omega,
            "prep_seconds": prep_s, "wall_seconds": time.perf_counter() - t0,
            "sample_steps": every, "angle_deg": block(ang), "angle_deg_second_half":
            block(ang[half:]), "torque": block(torque), "torque_second_half":
            block(torque[len(torque) // 2:]), "contacts_per_grain": contacts,
            "angle_trace": ang}


def compare(a_path: str, b_path: str) -> int:
    """Each (N, prep) present in both files: angle, torque, contacts; 1 if any differs > 3 σ."""
    a, b = (json.load(open(p)) for p in (a_path, b_path))
    bad = 0
    for ra in a["results"]:
        rb = next((r for r in b["results"] if (r["n"], r["prep"]) == (ra["n"], ra["prep"])), None)
        if rb is None:
            continue
        for key in ("angle_deg", "torque"):
            (m1, s1), (m2, s2) = ra[key], rb[key]
            sig = (m2 - m1) / math.hypot(s1, s2) if math.hypot(s1, s2) > 0 else 0.0
            bad += abs(sig) > 3
            print(f"N = {ra['n']} {ra['prep']}: {key} {ra.get('arch', '?')} {m1:.5g} ± {s1:.2g}, "
                  f"{rb.get('arch', '?')} {m2:.5g} ± {s2:.2g} ({sig:+.1f} σ)")
    print("statistics agree within 3 σ" if not bad else f"{bad} statistics differ by > 3 σ")
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="800,12800")
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--omega", action="store_true", help="scale at constant Ω, not Froude")
    ap.add_argument("--arch", default="cpu")
    ap.add_argument("--preps", default="full,quick", help="preparations to run (full, quick)")
    ap.add_argument("--cache", action="store_true",
                    help="take (and keep) the prepared states from tmill bench's cache "
                         "(preparation time 0 when cached)")
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--compare", nargs=2, metavar="JSON", help="compare two runs' statistics")
    a = ap.parse_args()
    if a.compare:
        return compare(*a.compare)
    preps = [p for p in a.preps.split(",") if p]
    scaling = "omega" if a.omega else "froude"
    when = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    print(f"prep_check {when}, load {os.getloadavg()[0]:.2f}, scaling {scaling}, "
          f"{a.samples} samples")
    out = []
    for n in (int(s) for s in a.sizes.split(",")):
        rows = [trace(n, p, a.samples, a.threads, scaling, a.arch, a.cache) for p in preps]
        out += rows
        for r in rows:
            print(f"N = {n:6d} {r['prep']:>5s}: prep {r['prep_seconds']:7.1f} s; angle "
                  f"{r['angle_deg'][0]:6.2f} ± {r['angle_deg'][1]:.2f}° (2nd half "
                  f"{r['angle_deg_second_half'][0]:6.2f} ± {r['angle_deg_second_half'][1]:.2f}); "
                  f"torque {r['torque'][0]:.5g} ± {r['torque'][1]:.2g} dyn cm (2nd half "
                  f"{r['torque_second_half'][0]:.5g} ± {r['torque_second_half'][1]:.2g}); "
                  f"contacts/grain {r['contacts_per_grain']:.3f}")
        if len(rows) != 2:
            continue
        f, q = rows
        for key in ("angle_deg", "torque"):
            (a1, s1), (a2, s2) = f[key], q[key]
            sig = (a2 - a1) / math.hypot(s1, s2)
            print(f"    {key}: quick − full = {a2 - a1:+.4g} ({sig:+.1f} σ)")
        sys.stdout.flush()
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"date": when, "scaling": scaling, "results": out}, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
