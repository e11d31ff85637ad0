"""Conservation laws: momentum to round-off, energy of a conservative system."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tmill.engine.simulation import Simulation
from tmill.neighbours_np import pairs_within
from tmill.scene import load_scene

BOX = [{"point": [-1, 0], "normal": [1, 0]}, {"point": [1, 0], "normal": [-1, 0]},
       {"point": [0, -1], "normal": [0, 1]}, {"point": [0, 1], "normal": [0, -1]}]


def gas(n: int, contact: dict, walls=None, scheme="gear5", c0=0.15, steps_per_contact=50.0):
    seed = load_scene({"grains": {"count": n, "radius": [0.05, 0.1], "seed": 5,
                                  "region": [-1, -1, 1, 1]}})
    vel = np.random.default_rng(5).normal(0.0, 3.0, (n, 2))
    meff = 0.5 * seed.mass.min()
    dt = math.pi * math.sqrt(meff / 8e6) / steps_per_contact  # t_c of the smallest pair / 50
    data = {"grains": {"positions": seed.position.tolist(), "radii": seed.radius.tolist(),
                       "velocities": vel.tolist()},
            "contact": contact, "gravity": {"g": 0.0},
            "integrator": {"dt": dt, "scheme": scheme, "gear_c0": c0},
            "run": {"frame_interval": dt}, "engine": {"steps_per_call": 5000}}
    if walls:
        data["walls"] = walls
    return load_scene(data)


@pytest.mark.parametrize("scheme, c0, bound", [
    ("gear5", 3 / 16, 1e-4), ("gear5", 3 / 20, 1e-4),
    # Verlet is symplectic: no secular drift, but its per-collision error is larger; measured
    # 1.4e-4 at t_c/50 in this box.
    ("verlet", 0.15, 3e-4),
])
def test_energy_drift_frictionless_undamped_box(scheme, c0, bound):
    """40 grains in a box, μ = 0, no damping, dt = t_c/50: |ΔE|/E over 10⁵ steps.

    What remains is not a secular drift but a random walk of per-collision errors: the force
    Yξ has a kink at contact onset and release, and the error it leaves depends on where in a
    step the kink falls (up to ~2e-4 of the pair's energy at t_c/50, O((ω₀Δt)²)). Speeds of
    3 cm/s give ~90 grain–grain collisions in the 10⁵ steps (counted: the drift must be
    measured over collisions); measured |ΔE|/E 5e-7 (Gear, c₀ = 3/16), 8e-7 (Verlet) with the
    crossing correction.
    """
    sc = gas(40, {"gamma_n": 0.0, "gamma_t": 0.0, "mu": 0.0}, BOX, scheme, c0)
    sim = Simulation(sc)
    e0 = sim.energies()["total"]
    collisions = run_counting_collisions(sim, 100_000)
    e1 = sim.energies()["total"]
    # The drift is measured over real collisions (~90 grain pairs meet in these 10⁵ steps).
    assert collisions >= 30, collisions
    assert abs(e1 - e0) / e0 < bound
    sim.close()


def run_counting_collisions(sim: Simulation, steps: int, every: int = 1000) -> int:
    """Run ``steps`` steps and count grain–grain collisions: pairs whose velocities both
    changed by more than 10⁻³ cm/s over an interval of ``every`` steps (20 contact times here)
    and that are within touching distance plus the interval's travel at its end. Without
    gravity, damping or friction nothing else changes a velocity. A pair touching across an
    interval's end may count twice: a census, not an exact count."""
    rad = sim.scene.radius
    _x, v = sim.kinematics()
    count = 0
    for _ in range(steps // every):
        sim.run(steps=every)
        x1, v1 = sim.kinematics()
        changed = np.linalg.norm(v1[:, :2] - v[:, :2], axis=1) > 1e-3
        travel = 2.0 * every * sim.scene.dt * float(np.abs(v1[:, :2]).max())
        i, j, _d = pairs_within(x1[:, :2], rad, travel)
        count += int(np.count_nonzero(changed[i] & changed[j]))
        v = v1
    return count


def test_momentum_is_conserved_to_round_off_with_friction_and_damping():
    sc = gas(40, {}, walls=None)
    sim = Simulation(sc)
    _x, v = sim.kinematics()
    m = sc.mass[:, None]
    p0 = (m * v[:, :2]).sum(axis=0)
    sim.run(steps=20_000)
    _x, v = sim.kinematics()
    p1 = (m * v[:, :2]).sum(axis=0)
    scale = float(np.sum(m[:, 0] * np.hypot(*v[:, :2].T)))
    assert np.abs(p1 - p0).max() < 1e-12 * scale
    sim.close()
