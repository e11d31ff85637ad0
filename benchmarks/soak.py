"""Soak test (outside the default suite): the paper's 19 rad/s drum for 10⁶ steps, guards on.

    python benchmarks/soak.py                 # 10⁶ steps (scenes/mill-omega19.toml)
    python benchmarks/soak.py --steps 200000  # shortened
    python benchmarks/soak.py --threads 1

Runs the Simulation in blocks with the run-time guards of tmill/engine/guards.py (energy,
escape) and the kernels' own NaN/overlap guards, and after every block checks independently:
no non-finite position or velocity, every grain centre inside the drum (|x| ≤ R − r + tolerance),
and the resident memory (VmRSS). Prints one table row per block and a verdict; exits 1 if a
check failed or RSS grew by more than --rss-slack MiB after the first block (warm-up: Taichi
compiles its kernels in the first block).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def rss_mib() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=str(ROOT / "scenes" / "mill-omega19.toml"))
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--blocks", type=int, default=10)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--rss-slack", type=float, default=20.0, metavar="MiB")
    args = ap.parse_args(argv)

    from tmill.engine.guards import guard_operations
    from tmill.engine.simulation import Simulation
    from tmill.errors import SimulationError
    from tmill.scene import load_scene

    scene = load_scene(args.scene)
    sim = Simulation(scene, threads=args.threads)
    sim.operations += guard_operations(sim)
    R = scene.mill.radius
    block = max(1, args.steps // args.blocks)
    print(f"soak: {scene.name}, N = {scene.n}, Ω = {scene.drum_omega} rad/s, dt = {scene.dt:g} s, "
          f"{args.steps} steps in blocks of {block} "
          f"(settle {scene.schedule.settle_steps} steps at rest)")
    print(f"{'step':>9} {'t (s)':>8} {'steps/s':>9} {'RSS MiB':>8} {'max |v| cm/s':>13} "
          f"{'max r/(R-a)':>11} {'E_kin erg':>11}  ok")
    ok, rss = True, []
    t_start = time.perf_counter()
    while sim.step < args.steps:
        t0 = time.perf_counter()
        n0 = sim.step
        try:
            sim.run_until(min(args.steps, sim.step + block))
        except SimulationError as exc:
            print(f"FAIL at step {sim.step}: {exc}")
            return 1
        s = sim.state()
        pos, vel = s["position"], s["velocity"]
        finite = bool(np.isfinite(pos).all() and np.isfinite(vel).all())
        reach = float(np.max(np.hypot(pos[:, 0], pos[:, 1]) / (R - s["radius"])))
        inside = reach <= 1.0 + 0.3 * float(s["radius"].min()) / R  # overlap guard's allowance
        ek = 0.5 * float(np.sum(s["mass"] * np.sum(vel**2, axis=1)))
        rss.append(rss_mib())
        row_ok = finite and inside
        ok &= row_ok
        rate = (sim.step - n0) / max(time.perf_counter() - t0, 1e-9)
        print(f"{sim.step:9d} {sim.time:8.3f} {rate:9.0f} {rss[-1]:8.1f} "
              f"{float(np.abs(vel).max()):13.2f} {reach:11.4f} {ek:11.4g}  "
              f"{'yes' if row_ok else 'NO'}", flush=True)
    sim.close()
    growth = max(rss[1:], default=rss[0]) - rss[min(1, len(rss) - 1)] if rss else 0.0
    flat = growth <= args.rss_slack
    print(f"done: {sim.step} steps in {time.perf_counter() - t_start:.0f} s; no NaN: "
          f"{'yes' if ok else 'NO'}; no escape: {'yes' if ok else 'NO'}; RSS growth after the "
          f"first block {growth:.1f} MiB ({'flat' if flat else 'GROWING'})")
    return 0 if ok and flat else 1


if __name__ == "__main__":
    sys.exit(main())
