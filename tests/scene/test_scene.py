"""Scene loading and validation: every bad input gets a SceneError naming its key path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import ROOT, SCENES
from tmill.errors import SceneError
from tmill.scene import ContactSection, load_scene, schema_markdown

BASE = {"grains": {"count": 50, "radius": [0.05, 0.11], "seed": 3},
        "mill": {"diameter": 3.0, "omega": 1.0}}


def bad(overrides: dict, key: str, scene: dict | None = None) -> str:
    with pytest.raises(SceneError) as info:
        load_scene(scene if scene is not None else BASE, overrides=overrides)
    assert info.value.key == key, str(info.value)
    assert "\n" not in str(info.value)
    return str(info.value)


def test_paper_scenes_share_the_base_and_differ_in_omega():
    scenes = [load_scene(SCENES / f"mill-omega{w}.toml") for w in ("02", "10", "19")]
    assert [s.drum_omega for s in scenes] == [2.0, 10.0, 19.0]
    assert [s.name for s in scenes] == ["mill-omega02", "mill-omega10", "mill-omega19"]
    for s in scenes:
        assert s.n == 800 and s.mill.diameter == 8.0
        assert 0.05 <= s.radius.min() and s.radius.max() <= 0.11
        np.testing.assert_array_equal(s.position, scenes[0].position)  # same seed, same grains
        # Paper defaults reach the run untouched.
        assert s.contact == ContactSection(stiffness=8e6, gamma_n=800.0, gamma_t=3000.0, mu=0.5,
                                           clamp_normal=False)


def test_insertion_is_seeded_non_overlapping_and_inside_the_drum():
    a = load_scene(BASE)
    b = load_scene(BASE)
    np.testing.assert_array_equal(a.position, b.position)
    c = load_scene(BASE, overrides={"grains.seed": 4})
    assert not np.array_equal(a.position, c.position)
    d = np.hypot(*(a.position[:, None] - a.position[None]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert (d >= a.radius[:, None] + a.radius[None]).all()
    assert (np.hypot(*a.position.T) + a.radius <= 1.5).all()


def test_masses_follow_the_mass_model():
    s = load_scene(BASE)
    np.testing.assert_allclose(s.mass, 2.5 * math.pi * s.radius**2, rtol=1e-15)
    np.testing.assert_allclose(s.inertia, 0.5 * s.mass * s.radius**2, rtol=1e-15)
    sp = load_scene(BASE, overrides={"grains.mass_model": "sphere", "integrator.dt": 5e-7})
    np.testing.assert_allclose(sp.mass, 2.5 * 4 / 3 * math.pi * sp.radius**3, rtol=1e-15)
    np.testing.assert_allclose(sp.inertia, 0.4 * sp.mass * sp.radius**2, rtol=1e-15)


def test_times_become_integer_steps_once():
    s = load_scene(BASE, overrides={"run.settle_time": 0.1, "run.spinup_time": 0.05,
                                    "run.measure_time": 0.1, "run.frame_interval": 0.01,
                                    "integrator.dt": 5e-6})
    sc = s.schedule
    assert (sc.settle_steps, sc.spinup_steps, sc.frame_every) == (20000, 10000, 2000)
    assert sc.n_frames == 10
    assert sc.total_steps == 50000


@pytest.mark.parametrize("overrides, key", [
    ({"grains.cout": 5}, "grains.cout"),
    ({"mill.omgea": 5}, "mill.omgea"),
    ({"grains.count": "many"}, "grains.count"),
    ({"grains.count": 2.5}, "grains.count"),
    ({"grains.count": 0}, "grains.count"),
    ({"grains.radius": [0.1]}, "grains.radius"),
    ({"grains.radius": [0.2, 0.1]}, "grains.radius"),
    ({"grains.radius": [-0.1, 0.1]}, "grains.radius[0]"),
    ({"grains.density": 0.0}, "grains.density"),
    ({"grains.density": float("nan")}, "grains.density"),
    ({"grains.mass_model": "cube"}, "grains.mass_model"),
    ({"contact.stiffness": -1.0}, "contact.stiffness"),
    ({"contact.mu": float("inf")}, "contact.mu"),
    ({"contact.model": "hooke"}, "contact.model"),
    ({"contact.model": "hooke_history", "contact.stiffness_t": -1.0}, "contact.stiffness_t"),
    ({"mill.diameter": 0.0}, "mill.diameter"),
    ({"gravity.g": -9.0}, "gravity.g"),
    ({"integrator.scheme": "euler"}, "integrator.scheme"),
    ({"integrator.dt": 0.0}, "integrator.dt"),
    ({"run.frame_interval": 0.0}, "run.frame_interval"),
    ({"run.measure_time": -1.0}, "run.measure_time"),
    ({"output.contacts": "yes"}, "output.contacts"),
    ({"bogus.key": 1}, "bogus.key"),
])
def test_bad_values_name_their_key(overrides, key):
    bad(overrides, key)


def test_a_stiff_tangential_spring_or_hertz_contact_tightens_the_dt_bound():
    """k_t acts on the surfaces' sliding, which rotation carries too (ω_t² = 3 k_t/m_eff for a
    disc): 2/7 of Y is below Y's bound, k_t = Y is not; Hertz at k_n = Y/√(R ξ) with
    ξ = 10 % of R is stiffer than Y at the smallest grains."""
    base = {"integrator.dt": 8e-6}  # Y's bound at these radii: 1.07e-5 s
    load_scene(BASE, overrides={**base, "contact.model": "hooke_history"})
    msg = bad({**base, "contact.model": "hooke_history", "contact.stiffness_t": 8e6},
              "integrator.dt")
    assert "use dt =" in msg
    bad({**base, "contact.model": "hertz_history", "contact.stiffness": 8e6 / 0.0025},
        "integrator.dt")


def test_dt_above_the_stability_bound_is_refused_with_a_suggestion():
    msg = bad({"integrator.dt": 5e-5}, "integrator.dt")
    assert "stability bound" in msg and "use dt =" in msg


def test_frame_interval_must_be_whole_steps():
    msg = bad({"run.frame_interval": 1.25e-5, "integrator.dt": 1e-5}, "run.frame_interval")
    assert "whole number of steps" in msg


def test_grains_that_cannot_be_inserted():
    msg = bad({"grains.count": 5000}, "grains.count")
    assert "cannot insert" in msg


def test_random_insertion_without_a_drum_needs_a_region():
    scene = {"grains": {"count": 10, "radius": [0.1, 0.1]}}
    bad({}, "grains.region", scene)
    ok = load_scene({"grains": {"count": 10, "radius": [0.1, 0.1], "region": [0, 0, 2, 2]}})
    assert ok.n == 10 and (ok.position >= 0.1 - 1e-12).all() and (ok.position <= 1.9 + 1e-12).all()


def test_explicit_grains_overlapping_or_outside_the_drum():
    two = {"grains": {"positions": [[0, 0], [0.15, 0]], "radii": [0.1, 0.1]}}
    msg = bad({}, "grains.positions[1]", two)
    assert "overlaps grain 0" in msg
    assert load_scene(two, overrides={"grains.allow_overlap": True}).n == 2
    outside = {"grains": {"positions": [[0, 0], [0.95, 0]], "radii": [0.1, 0.1]},
               "mill": {"diameter": 2.0}}
    msg = bad({}, "grains.positions[1]", outside)
    assert "outside the drum" in msg
    mismatch = {"grains": {"positions": [[0, 0], [1, 0]], "radii": [0.1]}}
    bad({}, "grains.positions", mismatch)


def test_mixing_random_and_explicit_grains_is_refused():
    both = {"grains": {"count": 3, "radius": [0.1, 0.1], "positions": [[0, 0]], "radii": [0.1]},
            "mill": {}}
    bad({}, "grains", both)


def test_walls_are_validated_and_normalised():
    scene = {"grains": {"positions": [[0, 1]], "radii": [0.1]},
             "walls": [{"point": [0, 0], "normal": [0, 2]}]}
    s = load_scene(scene)
    assert s.walls[0].normal == (0.0, 1.0)
    scene["walls"] = [{"point": [0, 0], "normal": [0, 0]}]
    bad({}, "walls[0].normal", scene)
    scene["walls"] = [{"point": [0, 0]}]
    bad({}, "walls[0].normal", scene)


def test_extends_inherits_and_reports_missing_base(tmp_path):
    base = tmp_path / "base.toml"
    base.write_text('[grains]\ncount = 20\nradius = [0.05, 0.1]\n[mill]\ndiameter = 3.0\n')
    child = tmp_path / "child.toml"
    child.write_text('extends = "base.toml"\n[mill]\nomega = 4.0\n')
    s = load_scene(child)
    assert s.name == "child" and s.n == 20 and s.drum_omega == 4.0 and s.mill.diameter == 3.0
    orphan = tmp_path / "orphan.toml"
    orphan.write_text('extends = "nowhere.toml"\n')
    with pytest.raises(SceneError, match="extends"):
        load_scene(orphan)
    loop = tmp_path / "loop.toml"
    loop.write_text('extends = "loop.toml"\n')
    with pytest.raises(SceneError, match="circular"):
        load_scene(loop)


def test_malformed_and_non_utf8_files(tmp_path):
    broken = tmp_path / "broken.toml"
    broken.write_text("[grains\ncount = 3\n")
    with pytest.raises(SceneError, match="invalid TOML"):
        load_scene(broken)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe[grains]")
    with pytest.raises(SceneError, match="UTF-8"):
        load_scene(binary)
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene(tmp_path / "missing.toml")


def test_docs_scenes_md_is_current():
    doc = ROOT / "docs" / "scenes.md"
    assert doc.read_text() == schema_markdown(), "run: python -m tmill.scene > docs/scenes.md"


def test_sections_have_exactly_the_keys_of_the_table():
    """The typed sections and the key table are one definition: same names, same order."""
    import dataclasses

    from tmill.scene import SECTIONS, SUB_TABLES
    from tmill.scene.model import SECTION_TYPES

    assert set(SECTION_TYPES) == set(SECTIONS)
    for name, keys in SECTIONS.items():
        fields = [f.name for f in dataclasses.fields(SECTION_TYPES[name])]
        subs = [sub for sub, top in SUB_TABLES.items() if top == name]  # tables inside, last
        assert fields == [k.name for k in keys] + subs, name


def test_resolved_scene_round_trips_through_its_dict():
    """A run file stores ``to_dict()`` as JSON and gives back an equal SceneConfig."""
    import json

    from tmill.scene import resolve

    s = load_scene(SCENES / "mill-omega19.toml", overrides={
        "walls": [{"point": [0.0, -3.0], "normal": [0.0, 2.0]}]})
    back = resolve(json.loads(json.dumps(s.to_dict())))
    assert back == s.config()
    assert back.walls[0].normal == (0.0, 1.0) and back.mill.omega == 19.0


def test_schedule_owns_the_phase_rule():
    s = load_scene(BASE, overrides={"run.settle_time": 0.1, "run.spinup_time": 0.05,
                                     "run.measure_time": 0.1, "run.frame_interval": 0.01,
                                     "mill.omega": 7.0, "integrator.dt": 5e-6})
    sc = s.schedule
    settle, start = sc.settle_steps, sc.measure_start
    assert (settle, start, sc.total_steps) == (20000, 30000, 50000)
    assert sc.omega_at(settle - 1) == 0.0 and sc.omega_at(settle) == 7.0
    assert [sc.phase(k) for k in (0, settle, start)] == ["settle", "spin-up", "measure"]
    assert sc.phases(19000, 3000) == [(1000, 0.0), (2000, 7.0)]
    assert sc.phases(25000, 100) == [(100, 7.0)]
    assert sc.remaining(45000) == 5000 and sc.remaining(60000) == 0
    frames = list(sc.frame_steps())
    assert len(frames) == sc.n_frames and frames[0] == start + 2000 and frames[-1] == 50000


def test_a_density_whose_masses_underflow_is_one_line():
    """Found by the input fuzzing: 5e-303 g/cm³ made the effective masses underflow to zero
    and the time-step check divide by it."""
    with pytest.raises(SceneError) as err:
        load_scene(ROOT / "scenes" / "tests" / "small-mill.toml", {"grains.density": 5e-303})
    assert err.value.key == "grains.density" and "\n" not in str(err.value)
