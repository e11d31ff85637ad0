"""The engine's Verlet list and contact list against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from tmill.engine.simulation import Simulation
from tmill.frame import DRUM
from tmill.neighbours_np import pairs_within
from tmill.scene import load_scene


def brute_pairs(pos, rad, extra):
    d = np.hypot(*(pos[:, None] - pos[None]).transpose(2, 0, 1))
    i, j = np.nonzero(np.triu(d < rad[:, None] + rad[None] + extra, 1))
    return set(zip(i.tolist(), j.tolist(), strict=True))


def check(sim: Simulation) -> None:
    """The list holds exactly the pairs within the cutoff at the positions it was built from,
    and the contacts found through it are exactly the overlapping pairs now."""
    x, _ = sim.kinematics()
    pos, rad = x[:, :2], sim.scene.radius
    built_at = sim.list_positions()
    listed = set(map(tuple, sim.neighbour_pairs().tolist()))
    assert listed == brute_pairs(built_at, rad, sim.spec.skin)
    c = sim.contacts()
    grain = c.j >= 0
    found = set(zip(c.i[grain].tolist(), c.j[grain].tolist(), strict=True))
    assert found == brute_pairs(pos, rad, 0.0)
    # The numpy cell search (used for validation and analysis) agrees as well.
    i, j, _d = pairs_within(built_at, rad, sim.spec.skin)
    assert set(zip(i.tolist(), j.tolist(), strict=True)) == listed
    # Drum contacts: exactly the grains overlapping the wall, though grains the last build
    # found far from it skip the test (near_drum).
    if sim.spec.has_drum:
        on_wall = np.hypot(pos[:, 0], pos[:, 1]) + rad > sim.spec.drum_radius
        assert set(c.i[c.j == DRUM].tolist()) == set(np.nonzero(on_wall)[0].tolist())


def test_random_grains_in_a_drum_list_equals_brute_force():
    sc = load_scene({"grains": {"count": 300, "radius": [0.05, 0.11], "seed": 11},
                     "mill": {"diameter": 4.0}, "engine": {"skin": 0.03}})
    sim = Simulation(sc)
    check(sim)
    sim.run(steps=3000)  # grains fall: the list is rebuilt several times
    assert sim.rebuilds > 1
    check(sim)
    assert (sim.contacts().j == DRUM).any()  # the drum check above was not vacuous
    sim.close()


@pytest.mark.parametrize("seed", [0, 1])
def test_edge_placed_grains_list_equals_brute_force(seed):
    """Grains on cell boundaries, at the grid border, touching exactly, and outside the grid."""
    rng = np.random.default_rng(seed)
    r = 0.1
    cell = 2 * r + 0.04  # the engine's cell size for this scene (2 R_max + skin)
    lo = -2.0
    xs = lo + cell * np.arange(12)  # exactly on cell boundaries of a drum-less grid
    pos = [[x, 0.0] for x in xs[::2]]
    pos += [[0.5, 0.5], [0.5 + 2 * r, 0.5]]  # touching exactly: not a contact, but listed
    pos += [[3.0, 3.0], [3.0 + 2 * r + 0.039, 3.0]]  # just inside the skin
    pos += [[3.0, -3.0], [3.0 + 2 * r + 0.041, -3.0]]  # just outside the skin
    pos += (rng.uniform(-1.5, 1.5, (40, 2))).tolist()
    pos = np.array(pos)
    rad = np.full(len(pos), r)
    sc = load_scene({"grains": {"positions": pos.tolist(), "radii": rad.tolist(),
                                "allow_overlap": True},
                     "contact": {"gamma_n": 0.0}, "gravity": {"g": 0.0},
                     "engine": {"skin": 0.04, "guard_overlap": 2.0}})
    sim = Simulation(sc)
    check(sim)
    sim.close()


def test_grains_far_outside_the_grid_are_still_found():
    """Without a drum the grid covers the initial grains; grains that fly off are clamped into
    its border cells, which must not lose any pair."""
    pos = [[0.0, 0.0], [0.5, 0.0], [0.0, 1.0], [0.21, 1.0], [1.0, 0.0], [1.0, 0.22]]
    vel = [[0.0, 0.0], [0.0, 0.0], [2000.0, 0.0], [2000.0, 0.0], [1500.0, 900.0],
           [1500.0, 900.0]]
    sc = load_scene({"grains": {"positions": pos, "radii": [0.1] * 6, "velocities": vel},
                     "gravity": {"g": 0.0}, "engine": {"skin": 0.04}})
    sim = Simulation(sc)
    sim.run(steps=10000)  # 0.05 s: the moving pairs are now ~100 cm outside the grid
    x, _ = sim.kinematics()
    assert abs(x[2, 0]) > 50 and abs(x[4, 0]) > 50
    check(sim)
    assert {(2, 3), (4, 5)} <= set(map(tuple, sim.neighbour_pairs().tolist()))
    sim.close()
