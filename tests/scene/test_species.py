"""Two or more materials: [[species]], [[contact_pairs]], contact_mixing, the typed interface
the engine reads (species, species_id, pair_contact) and the dt bound over pairs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from helpers import SCENES, assert_one_line_error
from tmill.errors import SceneError
from tmill.scene import load_scene, resolve
from tmill.scene.species import geometric, series
from tmill.scene.timescales import STABILITY_LIMIT, material_pairs, species_dt_bound

BALLS_ORE = SCENES / "mill-balls-ore.toml"
#: A small two-material drum: 6 balls and 60 ore grains in D = 3 cm.
TWO = {
    "grains": {"seed": 7},
    "species": [
        {"name": "ball", "count": 6, "radius": [0.2, 0.2], "density": 7.8},
        {"name": "ore", "count": 60, "radius": [0.05, 0.1]},
    ],
    "mill": {"diameter": 3.0, "omega": 5.0},
}


def two(**top) -> dict:
    """TWO with top-level keys replaced and the species tables updated: ``ball={...}``."""
    out = json.loads(json.dumps(TWO))
    for k, v in top.items():
        if k in ("ball", "ore"):
            out["species"][0 if k == "ball" else 1].update(v)
        else:
            out[k] = v
    return out


def bad(scene: dict, key: str) -> str:
    with pytest.raises(SceneError) as info:
        load_scene(scene)
    assert info.value.key == key, str(info.value)
    assert "\n" not in str(info.value)
    return str(info.value)


# -- insertion -----------------------------------------------------------------------------------
def test_the_ball_ore_scene_inserts_each_species_with_its_radii_and_masses():
    s = load_scene(BALLS_ORE)
    ball, ore = s.species
    assert (ball.name, ball.count, ball.density, ore.name, ore.count, ore.density) == (
        "ball", 31, 7.8, "ore", 383, 2.5)
    assert s.species_id.dtype == np.int32 and s.species_id.shape == (s.n,)
    np.testing.assert_array_equal(np.bincount(s.species_id), [31, 383])
    # Grains are stored species by species, in table order.
    assert (s.species_id[:31] == 0).all() and (s.species_id[31:] == 1).all()
    b, o = s.species_id == 0, s.species_id == 1
    assert (s.radius[b] == 0.3).all()
    assert 0.05 <= s.radius[o].min() and s.radius[o].max() <= 0.11 and s.radius[o].std() > 0.01
    np.testing.assert_array_equal(s.mass[b], 7.8 * np.pi * s.radius[b] ** 2)
    np.testing.assert_array_equal(s.mass[o], 2.5 * np.pi * s.radius[o] ** 2)
    np.testing.assert_array_equal(s.inertia, 0.5 * s.mass * s.radius ** 2)
    # The paper's fill (33.5 % of the drum expected), not the 65 % of 60 balls and 740 ore.
    assert 0.31 < float(np.sum(np.pi * s.radius ** 2)) / (np.pi * 16.0) < 0.35
    # Inside the drum, no overlaps, at rest.
    assert (np.hypot(*s.position.T) + s.radius <= 4.0).all()
    d = np.hypot(*(s.position[:, None] - s.position[None]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert (d >= s.radius[:, None] + s.radius[None]).all()
    assert not s.velocity.any() and not s.spin.any()
    assert s.contact.model == "hooke_history"


def test_insertion_is_deterministic_and_mixes_the_species():
    a, b = load_scene(TWO), load_scene(TWO)
    for name in ("position", "radius", "mass", "inertia", "species_id"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    c = load_scene(TWO, overrides={"grains.seed": 8})
    assert not np.array_equal(a.position, c.position)
    # Both species are spread over the drum, not one on top of the other.
    ys = [a.position[a.species_id == k, 1] for k in (0, 1)]
    assert ys[0].min() < ys[1].mean() < ys[0].max()


def test_species_defaults_come_from_grains_and_contact():
    s = load_scene(two(grains={"seed": 7, "density": 3.0, "mass_model": "sphere"},
                       integrator={"dt": 1e-6}))
    ball, ore = s.species
    assert (ball.density, ore.density) == (7.8, 3.0)
    assert ball.mass_model == ore.mass_model == "sphere"
    c = s.contact
    assert (ore.stiffness, ore.gamma_n, ore.gamma_t, ore.mu) == (
        c.stiffness, c.gamma_n, c.gamma_t, c.mu)
    assert ore.stiffness_t == c.kt and c.stiffness_t is None
    o = s.species_id == 1
    np.testing.assert_array_equal(s.mass[o], 3.0 * 4.0 / 3.0 * np.pi * s.radius[o] ** 3)
    np.testing.assert_array_equal(s.inertia, 0.4 * s.mass * s.radius ** 2)
    # k_t follows the species' own stiffness unless [contact] sets k_t.
    s2 = load_scene(two(ball={"stiffness": 7e6}))
    assert s2.species[0].stiffness_t == 7e6 * 2 / 7
    s3 = load_scene(two(ball={"stiffness": 7e6}, contact={"stiffness_t": 1e6}))
    assert s3.species[0].stiffness_t == 1e6


# -- the pair laws ---------------------------------------------------------------------------------
def test_unlisted_pairs_mix_series_and_geometric():
    s = load_scene(two(ball={"stiffness": 4e7, "gamma_n": 200.0, "mu": 0.2, "gamma_t": 0.0},
                       contact={"stiffness": 1e7, "gamma_n": 800.0, "mu": 0.8}))
    ball, ore, wall = 0, 1, 2
    bo = s.pair_contact(ball, ore)
    assert bo == s.pair_contact(ore, ball)
    assert bo.stiffness == pytest.approx(2 * 4e7 * 1e7 / 5e7)  # 1.6e7
    assert bo.gamma_n == pytest.approx(math.sqrt(200.0 * 800.0))  # 400
    assert bo.mu == pytest.approx(math.sqrt(0.2 * 0.8))  # 0.4
    assert bo.gamma_t == 0.0  # a dashpot-free material gives dashpot-free pairs
    assert bo.stiffness_t == pytest.approx(bo.stiffness * 2 / 7)
    # The ore has [contact]'s values, so ore–ore and ore–wall are [contact]'s exactly.
    for pair in ((ore, ore), (ore, wall)):
        law = s.pair_contact(*pair)
        assert (law.stiffness, law.gamma_n, law.gamma_t, law.mu, law.kt) == (
            1e7, 800.0, 3000.0, 0.8, s.contact.kt)
    assert s.pair_contact(ball, ball).stiffness == 4e7
    assert s.pair_contact(ball, wall) == bo  # the wall's material is [contact]'s
    assert all(s.pair_contact(a, b).model == s.contact.model for a in range(3) for b in range(2))
    # Walls never touch; the entry is there so that a full table can be built.
    ww = s.pair_contact(wall, wall)
    assert (ww.stiffness, ww.gamma_n, ww.mu, ww.kt) == (1e7, 800.0, 0.8, s.contact.kt)
    with pytest.raises(IndexError):
        s.pair_contact(0, 3)


def test_the_rule_keeps_one_material_exact():
    for x in (8e6, 3000.0, 0.5, 1 / 3, 0.0):
        assert series(x, x) == x and geometric(x, x) == x
    assert series(0.0, 5.0) == 0.0 and geometric(0.0, 5.0) == 0.0
    assert series(1.0, 3.0) == 1.5 and geometric(2.0, 8.0) == 4.0


def test_listed_pairs_override_the_rule():
    s = load_scene(two(ball={"stiffness": 4e7},
                       contact_pairs=[{"between": ["ore", "ball"], "mu": 0.1, "stiffness": 2e7},
                                      {"between": ["wall", "ball"], "stiffness_t": 1e5}]))
    bo = s.pair_contact(0, 1)
    assert (bo.mu, bo.stiffness, bo.stiffness_t) == (0.1, 2e7, 2e7 * 2 / 7)
    assert bo.gamma_n == s.contact.gamma_n  # left out: mixed (both materials have 800)
    bw = s.pair_contact(0, 2)
    assert bw.stiffness_t == 1e5 and bw.stiffness == pytest.approx(2 * 4e7 * 8e6 / 4.8e7)
    back = resolve(json.loads(json.dumps(s.to_dict())))
    assert back == s.config() and back.pair_contact(0, 1) == bo


def test_mixing_none_needs_every_pair_and_names_the_missing_one():
    msg = bad(two(contact_mixing="none",
                  contact_pairs=[{"between": ["ball", "ore"], "mu": 0.3}]), "contact_pairs")
    assert "ball–wall" in msg and 'between = ["ball", "wall"]' in msg and "ore–wall" in msg
    ok = load_scene(two(contact_mixing="none", ball={"stiffness": 4e7},
                        contact_pairs=[{"between": ["ball", "ore"], "mu": 0.3},
                                       {"between": ["ball", "wall"]},
                                       {"between": ["ore", "wall"], "gamma_n": 500.0}]))
    bo = ok.pair_contact(0, 1)
    # Nothing mixed: left-out values are [contact]'s.
    assert (bo.mu, bo.stiffness, bo.gamma_n) == (0.3, ok.contact.stiffness, ok.contact.gamma_n)
    assert ok.pair_contact(1, 2).gamma_n == 500.0 and ok.pair_contact(0, 0).stiffness == 4e7
    # Without a drum or walls the species–wall pairs cannot happen and need no entry.
    box = two(contact_mixing="none", contact_pairs=[{"between": ["ball", "ore"]}],
              grains={"seed": 7, "region": [-1.5, -1.5, 1.5, 1.5]})
    del box["mill"]
    assert load_scene(box).n == 66


# -- validation ----------------------------------------------------------------------------------
@pytest.mark.parametrize("scene, key, needle", [
    (two(grains={"count": 10, "radius": [0.1, 0.1]}), "grains.count", "not with [[species]]"),
    (two(grains={"radii": [0.1], "positions": [[0, 0]]}), "grains.positions", "species"),
    (two(ore={"name": "ball"}), "species[1].name", "unique"),
    (two(ore={"name": "wall"}), "species[1].name", "walls' material"),
    (two(ore={"name": "ore grains"}), "species[1].name", "letters, digits"),
    (two(ore={"count": 0}), "species[1].count", "≥ 1"),
    (two(ore={"radius": [0.1, 0.05]}), "species[1].radius", "min"),
    (two(ore={"density": -1.0}), "species[1].density", "> 0"),
    (two(ore={"colour": "grey"}), "species[1].colour", "unknown key"),
    ({**TWO, "species": [{"name": "x", "radius": [0.1, 0.1]}]}, "species[0].count", "required"),
    ({**TWO, "species": {"name": "x"}}, "species", "array of tables"),
    (two(contact_pairs=[{"between": ["ball", "steel"]}]), "contact_pairs[0].between",
     "unknown material 'steel'"),
    (two(contact_pairs=[{"between": ["ball", "ball"]}]), "contact_pairs[0].between",
     "own values"),
    (two(contact_pairs=[{"between": ["wall", "wall"]}]), "contact_pairs[0].between",
     "do not touch"),
    (two(contact_pairs=[{"between": ["ball", "ore"]}, {"between": ["ore", "ball"]}]),
     "contact_pairs[1].between", "listed twice"),
    (two(contact_pairs=[{"between": ["ball"]}]), "contact_pairs[0].between", "two names"),
    (two(contact_pairs=[{"between": ["ball", "ore"], "mu": -1.0}]), "contact_pairs[0].mu", "≥ 0"),
    (two(contact_mixing="harmonic"), "contact_mixing", "must be one of"),
    ({"grains": {"count": 5, "radius": [0.1, 0.1]}, "mill": {},
      "contact_pairs": [{"between": ["a", "b"]}]}, "contact_pairs", "needs [[species]]"),
    ({"grains": {"count": 5, "radius": [0.1, 0.1]}, "mill": {}, "contact_mixing": "none"},
     "contact_mixing", "only with [[species]]"),
    (two(ore={"count": 3000}), "species", "cannot insert"),
])
def test_bad_species_input_is_one_line_naming_the_key(scene, key, needle):
    assert needle in bad(scene, key)


@pytest.mark.cli
def test_the_cli_refuses_a_bad_species_scene_with_exit_2(tmp_path, run_cli):
    scene = tmp_path / "bad.toml"
    scene.write_text(BALLS_ORE.read_text().replace(
        '[[species]]\nname = "ore"', '[[species]]\nname = "ball"'))
    result = run_cli("run", scene, "--out", tmp_path / "x.h5")
    assert_one_line_error(result, "species[1].name", "unique")
    assert not (tmp_path / "x.h5").exists()


# -- time step -------------------------------------------------------------------------------------
def test_the_dt_bound_takes_the_stiffest_pair_with_its_lightest_meff():
    # A light bead (one, alone) with a stiff wall contact: the bead–wall pair (m_eff = m_bead)
    # limits, not the ore–ore pairs of [contact]'s stiffness that limit the same scene without it.
    scene = two(ball={"name": "bead", "count": 1, "radius": [0.05, 0.05], "density": 1.0},
                contact_pairs=[{"between": ["bead", "wall"], "stiffness": 1e9}])
    s = load_scene(scene, overrides={"integrator.dt": 1e-7})
    bound, rec, pair = species_dt_bound(s, s.mass, s.radius, s.species_id)
    bead = float(s.mass[s.species_id == 0][0])
    assert pair.label == "bead–wall" and pair.meff == bead
    assert bound == pytest.approx(STABILITY_LIMIT["gear5"] / math.sqrt(1e9 / bead))
    plain = load_scene(TWO)
    assert species_dt_bound(plain, plain.mass, plain.radius, plain.species_id)[2].label == (
        "ore–ore")
    # A species of one grain has no pair with itself.
    pairs = {p.label: p for p in material_pairs(s, s.mass, s.radius, s.species_id)}
    assert pairs["bead–bead"].meff == math.inf and set(pairs) == {
        "bead–bead", "bead–ore", "bead–wall", "ore–ore", "ore–wall"}
    assert s.dt_bound() == (bound, rec)
    assert s.contact_time() < load_scene(TWO).contact_time()
    msg = bad({**scene, "integrator": {"dt": 5e-6}}, "integrator.dt")
    assert "bead–wall" in msg and "use dt =" in msg


def test_classic_scenes_have_no_species_and_one_law():
    s = load_scene(SCENES / "mill-omega10.toml")
    assert s.species == () and s.contact_pairs == () and s.materials == ("grains", "wall")
    assert s.species_id.dtype == np.int32 and not s.species_id.any() and len(s.species_id) == 800
    assert s.pair_contact(0, 0) is s.contact and s.pair_contact(0, 1) is s.contact
    assert s.pair_contact(1, 1) is s.contact
    d = s.to_dict()
    assert not {"species", "contact_pairs", "contact_mixing"} & set(d)
