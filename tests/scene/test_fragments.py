"""Fragment placement (tmill.scene.fragments): conservation to round-off, fit, determinism and the
packing factors against the known optimal packings of k equal circles in a circle.

Round-off tolerances: mass to 4 ulp of M; linear momentum to 1e-14 of M(|V| + |ω|R); angular
momentum to 1e-13 of the parent's |L| scale (|I ω| + M |X| (|V| + |ω| R)); the pieces' centre of
mass to 1e-14 of (|X| + R).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tmill.scene.fragments import (
    Fragments,
    arrangement,
    equal_fractions,
    kinetic_energy_change,
    normalised,
    place_fragments,
    placement_factor,
)

#: Radius of the largest of k equal circles packed in a unit circle (Graham et al. 1998;
#: packomania), k = 2 … 8.
OPTIMAL = {2: 0.5, 3: 0.4641, 4: 0.4142, 5: 0.3702, 6: 0.3333, 7: 0.3333, 8: 0.3026}
EPS = np.finfo(float).eps

FRACTIONS = [equal_fractions(2), equal_fractions(3), equal_fractions(5), equal_fractions(8),
             (0.5, 0.3, 0.2), (0.7, 0.2, 0.1), (0.4, 0.3, 0.2, 0.1), (0.9, 0.05, 0.05)]


def _parent(shape: float = 0.5):
    """A parent off the origin, moving and spinning: X, V, ω, R, M, I (cgs)."""
    r, m = 0.11, 2.5 * math.pi * 0.11**2
    return np.array([1.7, -2.3]), np.array([31.0, -12.5]), 47.0, r, m, shape * m * r * r


def _place(fractions, seed: int = 7, shape: float = 0.5) -> tuple[tuple, Fragments]:
    parent = _parent(shape)
    return parent, place_fragments(*parent, fractions, np.random.default_rng(seed))


@pytest.mark.parametrize("fractions", FRACTIONS, ids=str)
def test_mass_and_momentum_are_kept_to_round_off(fractions):
    (x, v, w, r, m, i), p = _place(fractions)
    assert abs(p.mass.sum() - m) <= 4 * EPS * m
    assert np.allclose(p.mass, m * np.asarray(fractions), rtol=1e-12, atol=0.0)
    scale = m * (np.linalg.norm(v) + abs(w) * r)
    assert np.all(np.abs(p.mass @ p.velocities - m * v) <= 1e-14 * scale)
    com = p.mass @ p.positions / p.mass.sum()
    assert np.all(np.abs(com - x) <= 1e-14 * (np.linalg.norm(x) + r))


def _angular_momentum(pos, vel, mass, spin_inertia, about):
    d = pos - about
    return float(np.sum(mass * (d[..., 0] * vel[..., 1] - d[..., 1] * vel[..., 0]))
                 + spin_inertia)


@pytest.mark.parametrize("shape", [0.5, 0.4], ids=["disc", "sphere"])
@pytest.mark.parametrize("fractions", FRACTIONS, ids=str)
def test_angular_momentum_is_kept_about_the_centre_and_the_origin(fractions, shape):
    (x, v, w, r, m, i), p = _place(fractions, shape=shape)
    spin_l = float(np.sum(p.inertia * p.spins))
    scale = abs(i * w) + m * np.linalg.norm(x) * (np.linalg.norm(v) + abs(w) * r)
    for about in (x, np.zeros(2)):
        before = _angular_momentum(x[None], v[None], np.array([m]), i * w, about)
        after = _angular_momentum(p.positions, p.velocities, p.mass, spin_l, about)
        assert abs(after - before) <= 1e-13 * scale, (about, after, before)
    assert np.all(p.spins == p.spins[0])


@pytest.mark.parametrize("fractions", FRACTIONS, ids=str)
def test_pieces_keep_area_and_shape_factor_and_fit(fractions):
    (x, v, w, r, m, i), p = _place(fractions)
    assert p.radius**2 @ np.ones(len(p)) == pytest.approx(r * r, rel=1e-14)
    assert np.allclose(p.inertia / (p.mass * p.radius**2), i / (m * r * r), rtol=1e-12)
    assert np.array_equal(p.placed_radius, p.factor * p.radius) and 0.5 < p.factor < 1.0
    d = p.positions[:, None, :] - p.positions[None, :, :]
    gap = np.sqrt((d**2).sum(-1)) - (p.placed_radius[:, None] + p.placed_radius[None, :])
    assert np.all(gap[np.triu_indices(len(p), 1)] >= 0.0)  # no overlap at the placed radius
    assert np.all(np.linalg.norm(p.positions - x, axis=1) + p.placed_radius <= r)


def test_rigid_velocities_and_the_energy_change():
    (x, v, w, r, m, i), p = _place((0.5, 0.3, 0.2))
    d = p.positions - x
    assert np.allclose(p.velocities, v + w * np.stack([-d[:, 1], d[:, 0]], 1), rtol=0,
                       atol=1e-12 * np.abs(v).max())
    direct = (0.5 * np.sum(p.mass * (p.velocities**2).sum(1)) + 0.5 * np.sum(p.inertia *
              p.spins**2)) - (0.5 * m * v @ v + 0.5 * i * w * w)
    de = kinetic_energy_change(v, w, m, i, p)
    assert de == pytest.approx(direct, rel=1e-9, abs=1e-12 * 0.5 * m * v @ v)
    orbital = float(np.sum(p.mass * (d**2).sum(1)))
    assert orbital < i and p.spins[0] > 0.0  # a disc's pieces spin the same way
    assert de == pytest.approx(0.5 * w * w * orbital + 0.5 * p.spins[0]**2 * p.inertia.sum()
                               - 0.5 * i * w * w, rel=1e-9)
    # A still parent gives still pieces.
    q = place_fragments(x, np.zeros(2), 0.0, r, m, i, (0.5, 0.5), np.random.default_rng(0))
    assert np.all(q.velocities == 0.0) and np.all(q.spins == 0.0)
    assert kinetic_energy_change(np.zeros(2), 0.0, m, i, q) == 0.0


def test_same_generator_state_gives_bitwise_the_same_placement():
    a = _place((0.4, 0.3, 0.2, 0.1), seed=11)[1]
    b = _place((0.4, 0.3, 0.2, 0.1), seed=11)[1]
    c = _place((0.4, 0.3, 0.2, 0.1), seed=12)[1]
    for name in ("positions", "velocities", "spins", "placed_radius", "mass", "inertia"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    assert not np.array_equal(a.positions, c.positions)  # a different angle
    rng = np.random.default_rng(3)
    place_fragments(*_parent(), (0.5, 0.5), rng)
    assert rng.bit_generator.state == _advanced(3, 1)  # one draw per event


def _advanced(seed: int, draws: int) -> dict:
    rng = np.random.default_rng(seed)
    rng.random(draws)
    return rng.bit_generator.state


@pytest.mark.parametrize("k", sorted(OPTIMAL))
def test_equal_pieces_reach_the_optimal_packings(k):
    s = placement_factor(equal_fractions(k))
    piece = s * math.sqrt(1.0 / k)  # the placed radius of a piece of a unit parent
    assert piece == pytest.approx(OPTIMAL[k], rel=2e-3)
    assert piece <= OPTIMAL[k] * (1 + 1e-3)  # (the table is rounded to 4 digits)


def test_unequal_pieces_and_the_arrangement():
    f = (0.5, 0.3, 0.2)
    centres, s = arrangement(f)
    assert not centres.flags.writeable and centres.shape == (3, 2)
    assert np.all(np.abs(np.asarray(f) @ centres) < 1e-14)
    assert s == placement_factor(f) and 0.75 < s < 0.8
    assert arrangement(list(f))[0] is centres  # cached per tuple
    p = _place(f)[1]
    assert p.factor == s  # round-off of the turn never costs the placement its factor


def test_fractions_are_normalised_exactly():
    for f in ([1, 1, 1], [0.1] * 10, [0.5, 0.3, 0.2], [3.0, 2.0, 1.0, 1.0, 7.0]):
        g = normalised(f)
        assert sum(g) == 1.0 and all(x > 0 for x in g)
        assert g == normalised(g)  # idempotent: a stored scene reloads to the same tuple
    assert equal_fractions(4) == (0.25,) * 4
    with pytest.raises(ValueError):
        normalised([0.5, 0.0, 0.5])
    with pytest.raises(ValueError):
        place_fragments(*_parent(), (0.5, 0.4), np.random.default_rng(0))


def test_one_piece_is_the_parent():
    (x, v, w, r, m, i), p = _place((1.0,))
    assert p.factor == 1.0 and np.array_equal(p.positions, x[None])
    assert p.spins[0] == pytest.approx(w, rel=1e-15) and p.inertia[0] == i
