"""What a breakage event injects, and what breakage costs per step (docs/comminution.md).

Runs a grinding scene (default scenes/grinding-omega10.toml) with its measurement shortened and,
at every breakage check that changes the grains, the energy of the grains just before and just
after (kinetic, elastic; the potential energy of the grains that stay and of the pieces, whose
centre of mass is the parent's, is unchanged; fines take theirs away). Prints per event the
kinetic energy change of the pieces (their rigid-body share against the parent's) and per
check the change of the elastic energy, against the parents' kinetic energy and the bed's
elastic energy; then µs/step of the scene with and without [breakage] in one process,
alternating, median of ratios.

    python benchmarks/breakage_energy.py [SCENE] [--measure 0.5] [--rounds 5]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def energies(sim) -> tuple[float, float]:
    e = sim.energies()
    return e["kinetic_translational"] + e["kinetic_rotational"], e["elastic"]


def injected(scene_path: Path, measure: float) -> None:
    from tmill.engine.simulation import Simulation
    from tmill.scene import load_scene

    sc = load_scene(scene_path, {"run.measure_time": measure})
    sim = Simulation(sc)
    check = sim.breaker.check
    rows = []

    def watched(s):
        ids = s.grains.ids.copy()
        state = s.state()
        k0, el0 = energies(s)
        fines0 = s.breaker.fines_mass
        check(s)
        if np.array_equal(ids, s.grains.ids):
            return
        gone = ~np.isin(ids, s.grains.ids)
        parent_ke = float(np.sum(0.5 * state["mass"][gone] * np.sum(state["velocity"][gone] ** 2,
                                                                      axis=1)
                                 + 0.5 * state["inertia"][gone] * state["omega"][gone] ** 2))
        k1, el1 = energies(s)
        rows.append((int(gone.sum()), el1 - el0, k1 - k0, parent_ke, el0,
                     s.breaker.fines_mass - fines0))

    sim.operations[0].action = watched
    sim.run_until(sc.schedule.total_steps)
    events = sim.breaker.take()
    sim.close()
    a = np.array(rows)
    print(f"{scene_path.name}: {len(events)} events in {len(a)} checks over {measure} s")
    de = np.abs(events.energy)
    print(f"  pieces' kinetic energy − parent's, per event: median {np.median(de):.3g} erg, "
          f"max {de.max():.3g} erg")
    clean = a[a[:, 5] == 0.0]  # checks without fines (fines take energy away)
    if len(clean):
        print(f"  checks without fines ({len(clean)}): elastic change per event median "
              f"{np.median(clean[:, 1] / clean[:, 0]):.3g} erg, max "
              f"{np.max(clean[:, 1] / clean[:, 0]):.3g} erg (bed's elastic energy median "
              f"{np.median(clean[:, 4]):.3g} erg); parents' kinetic energy per event median "
              f"{np.median(clean[:, 3] / clean[:, 0]):.3g} erg")


def cost(scene_path: Path, rounds: int, steps: int) -> None:
    from tmill.engine.simulation import Simulation
    from tmill.scene import load_scene

    sc = load_scene(scene_path)
    plain = sc.to_dict()
    plain.pop("breakage")
    sims = {"breakage": Simulation(sc), "plain": Simulation(load_scene(plain))}
    start = sc.schedule.measure_start + sc.schedule.frame_every
    for s in sims.values():
        s.run_until(start)
    ratios = []
    for _ in range(rounds):
        t = {}
        for name, s in sims.items():
            t0 = time.perf_counter()
            s.run(steps=steps)
            t[name] = (time.perf_counter() - t0) / steps * 1e6
        ratios.append(t["breakage"] / t["plain"])
        print(f"  breakage {t['breakage']:.1f} µs/step ({sims['breakage'].n} grains), "
              f"plain {t['plain']:.1f} µs/step ({sims['plain'].n} grains)")
    print(f"  median cost ratio breakage/plain {np.median(ratios):.3f} over {rounds} rounds")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scene", nargs="?", default=str(ROOT / "scenes" / "grinding-omega10.toml"))
    p.add_argument("--measure", type=float, default=0.5, help="recorded time (s)")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--steps", type=int, default=20000)
    a = p.parse_args()
    from tmill import runtime

    runtime.init("cpu", 1)
    injected(Path(a.scene), a.measure)
    cost(Path(a.scene), a.rounds, a.steps)


if __name__ == "__main__":
    main()
