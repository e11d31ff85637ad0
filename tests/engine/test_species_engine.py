"""Two materials in the engine: every contact uses the law of its pair of materials.

Each pair of materials (ball–ore, ore–ore, each against the drum) gets its own Y, γ_N or μ, so
a contact computed with another pair's law shows at once in its recorded F_N or F_T."""

from __future__ import annotations

import numpy as np
import pytest

from tmill.engine.simulation import Simulation
from tmill.scene import load_scene

#: 6 balls among 60 ore grains in a 3 cm drum at rest; each pair of materials its own Y.
SCENE = {
    "grains": {"seed": 7},
    "species": [
        {"name": "ball", "count": 6, "radius": [0.2, 0.2], "density": 7.8,
         "stiffness": 2.0e7},
        {"name": "ore", "count": 60, "radius": [0.05, 0.1], "stiffness": 4.0e6, "mu": 0.0},
    ],
    "contact_pairs": [{"between": ["ball", "ore"], "stiffness": 1.0e7, "gamma_n": 500.0,
                       "mu": 0.3}],
    "contact": {"stiffness": 8.0e6},
    "mill": {"diameter": 3.0, "omega": 0.0},
    "integrator": {"dt": 2.0e-6},
    "run": {"settle_time": 0.25, "spinup_time": 0.0, "measure_time": 0.0},
}


@pytest.fixture(scope="module", params=["haff_werner", "hooke_history"])
def settled(request):
    scene = load_scene({**SCENE, "contact": {**SCENE["contact"], "model": request.param}})
    sim = Simulation(scene)
    sim.run(steps=scene.schedule.settle_steps)
    yield sim
    sim.close()


def test_each_contact_has_its_pairs_law(settled):
    """F_N = Y ξ − m_eff γ_N v_n with the pair's Y and γ_N, at every contact of a frame (the
    frame evaluates the law at the recorded state: exact to round-off)."""
    sim = settled
    sc = sim.scene
    s = sim.state()
    c = sim.contacts()
    kind, pos, rad, vel, m = sc.species_id, s["position"], s["radius"], s["velocity"], s["mass"]
    grain = c.j >= 0
    i, j = c.i[grain], c.j[grain]
    d = pos[i] - pos[j]
    dist = np.hypot(*d.T)
    xi = rad[i] + rad[j] - dist
    vn = np.sum((vel[i] - vel[j]) * d, axis=1) / dist
    meff = m[i] * m[j] / (m[i] + m[j])
    w = c.i[~grain]
    r = np.hypot(*pos[w].T)
    xw = rad[w] + r - sc.mill.radius
    vw = -np.sum(vel[w] * pos[w], axis=1) / r  # along the inward normal; the drum rests
    rows = [*zip(kind[i], kind[j], xi, vn, meff, c.fn[grain], strict=True),
            *zip(kind[w], [2] * len(w), xw, vw, m[w], c.fn[~grain], strict=True)]
    seen = set()
    for a, b, x, v, me, fn in rows:
        law = sc.pair_contact(int(a), int(b))
        expected = law.stiffness * x - me * law.gamma_n * v
        # 1e-6 dyn: F_N ~ 10³ dyn computed from positions ~1 cm, ξ ~ 10⁻⁴ cm (round-off).
        assert fn == pytest.approx(expected, rel=1e-7, abs=1e-6), (a, b)
        seen.add((min(a, b), max(a, b)))
    assert {(0, 1), (1, 1), (1, 2)} <= seen  # ball–ore, ore–ore, ore–drum all checked


def test_a_pair_without_friction_carries_no_tangential_force(settled):
    sim = settled
    c = sim.contacts()
    kind = sim.scene.species_id
    grain = c.j >= 0
    ore_ore = (kind[c.i] == 1) & (kind[np.maximum(c.j, 0)] == 1) & grain
    ball_ore = (kind[c.i] != kind[np.maximum(c.j, 0)]) & grain
    assert ore_ore.sum() > 20
    assert np.all(c.ft[ore_ore] == 0.0)
    assert np.all(np.abs(c.ft[ball_ore]) <= 0.3 * np.abs(c.fn[ball_ore]) * (1 + 1e-12) + 1e-9)
