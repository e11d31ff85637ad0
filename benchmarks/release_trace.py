"""How the bench drum's state and step cost evolve as its bed relaxes after the quick preparation.

    python benchmarks/release_trace.py [--size 100000] [--quick-tau 0.05,0.15] [--tau 3]
                                       [--blocks 24] [--threads 2] [--json F]

Takes ``tmill bench``'s prepared state of the N-grain drum at the paper's Froude number (cached,
or prepared with the ``--quick-tau DAMP,RELEASE`` recipe) and runs it on for ``--tau`` more
τ = √(D/g), in ``--blocks`` equal blocks. Per block: the time since the release began (τ), the
centre-of-mass angle atan2(x_cm, −y_cm) at the block's end (degrees), the drum's torque on the
grains over the block (dyn cm), contacts per grain at its end, steps per list build and the
step's cost (µs/step, ns per particle-step, from the block's wall time). It answers whether a
state released for less than the default 3 τ already costs what the steady state costs — the
question behind benchmarking N = 10⁶ from a short release. Timings are the VM's at the time:
run nothing else meanwhile.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time

from tmill.bench import prepare, speed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=100_000)
    ap.add_argument("--quick-tau", default="0.05,0.15", help="DAMP,RELEASE of the preparation (τ)")
    ap.add_argument("--tau", type=float, default=3.0, help="how long to run on (τ)")
    ap.add_argument("--blocks", type=int, default=24)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", metavar="FILE")
    a = ap.parse_args()
    damp, release = (float(s) for s in a.quick_tau.split(","))
    sim, prep_s = speed.prepared(a.size, threads=a.threads, scaling="froude", prep="quick",
                                 quick_tau=(damp, release),
                                 log=lambda m: print("  " + m, file=sys.stderr, flush=True))
    sc = sim.scene
    tau = prepare.tau(sc.mill.diameter, sc.gravity.g)
    block_steps = max(1, int(round(a.tau * tau / sc.dt / a.blocks)))
    sim.steps_per_call = min(block_steps, 600)
    m = sc.mass
    when = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    print(f"release_trace {when}, load {os.getloadavg()[0]:.2f}: N = {a.size}, D = "
          f"{sc.mill.diameter:.1f} cm, Ω = {sc.mill.omega:.3f} rad/s, τ = {tau:.4f} s, "
          f"prepared {damp:g} τ damped + {release:g} τ released (prep {prep_s:.0f} s), "
          f"{a.blocks} blocks of {block_steps} steps, {a.threads} threads")
    print(" t (τ)   angle (°)  torque (dyn cm)  contacts/grain  steps/build  µs/step  ns/p-step")
    rows = []
    for b in range(a.blocks):
        sim.reset_torque_average()
        r0 = sim.rebuilds
        t0 = time.perf_counter()
        sim.run(steps=block_steps)
        wall = time.perf_counter() - t0
        builds = sim.rebuilds - r0
        x, _ = sim.kinematics()
        row = {"t_tau": release + (b + 1) * block_steps * sc.dt / tau,
               "angle_deg": prepare.com_angle_deg(x, m),
               "torque": sim.frame().wall_torque,
               "contacts_per_grain": len(sim.contacts()) / a.size,
               "steps_per_build": block_steps / max(builds, 1),
               "us_per_step": 1e6 * wall / block_steps}
        rows.append(row)
        print(f"{row['t_tau']:6.3f}  {row['angle_deg']:9.2f}  {row['torque']:15.5g}  "
              f"{row['contacts_per_grain']:14.3f}  {row['steps_per_build']:11.1f}  "
              f"{row['us_per_step']:7.0f}  {1e3 * row['us_per_step'] / a.size:9.1f}", flush=True)
    sim.close()
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"date": when, "n": a.size, "tau_s": tau, "quick_tau": [damp, release],
                       "threads": a.threads, "block_steps": block_steps, "rows": rows}, fh,
                      indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
