"""The ``[breakage]`` table: loading, defaults, the stored dict, one-line errors naming the key."""

from __future__ import annotations

import json

import pytest

from helpers import SCENES
from tmill.cli import main
from tmill.errors import SceneError
from tmill.fracture import ImpactFracture, WeibullStress
from tmill.scene import load_scene, resolve
from tmill.scene.fragments import placement_factor
from tmill.scene.model import BreakageSection

SMALL = SCENES / "tests" / "small-mill.toml"  # radii [0.05, 0.11] cm
BALLS = SCENES / "mill-balls-ore.toml"  # species "ball" (0.3 cm) and "ore" ([0.05, 0.11] cm)
MINIMAL = {"breakage.model": "weibull", "breakage.min_radius": 0.02}


def _load(path=SMALL, **keys):
    over = dict(MINIMAL)
    over.update({f"breakage.{k}": v for k, v in keys.items()})
    return load_scene(path, overrides={k: v for k, v in over.items() if v is not None})


def test_a_scene_without_the_table_has_no_breakage_and_keeps_its_dict():
    scene = load_scene(SCENES / "mill-omega10.toml")
    assert scene.breakage is None
    d = scene.to_dict()
    assert "breakage" not in d
    assert list(d) == ["name", "description", "grains", "contact", "mill", "gravity",
                       "integrator", "run", "output", "engine", "walls"]


def test_defaults():
    b = _load().breakage
    assert isinstance(b, BreakageSection)
    assert (b.model, b.check_interval, b.fragments, b.min_radius, b.species) == (
        "weibull", 0.005, (0.5, 0.5), 0.02, None)
    assert (b.capacity, b.pressure) == (4.0, 3000.0)
    w, e = WeibullStress(), ImpactFracture()
    assert (b.sigma0, b.modulus, b.r0, b.dim, b.tau, b.thickness) == (
        w.sigma0, w.modulus, w.r0, w.dim, w.tau, w.thickness)
    assert (b.e_inf, b.d0, b.phi, b.sigma_ln, b.energy, b.split, b.damage, b.gamma) == (
        e.e_inf, e.d0, e.phi, e.sigma_ln, e.energy, e.split, e.damage, e.gamma)


@pytest.mark.parametrize("given, fractions", [
    (3, (1 / 3, 1 / 3, 1 - 2 / 3)),
    (4, (0.25,) * 4),
    ([0.5, 0.3, 0.2], (0.5, 0.3, 0.2)),
    ([0.5, 0.25, 0.25 + 5e-10], None),  # within 1e-9 of 1: normalised
])
def test_fragments_as_a_count_or_fractions(given, fractions):
    f = _load(fragments=given).breakage.fragments
    assert isinstance(f, tuple) and all(isinstance(x, float) for x in f)
    assert sum(f) == 1.0 and len(f) == (given if isinstance(given, int) else len(given))
    if fractions is not None:
        assert f == pytest.approx(fractions, rel=1e-15)


@pytest.mark.parametrize("path, keys", [
    (SMALL, {"model": "threshold", "pressure": 2500.0, "fragments": [0.5, 0.3, 0.2]}),
    (SMALL, {"model": "energy", "energy": "dissipated", "split": "kinetic", "damage": True,
             "gamma": 3.0}),
    (BALLS, {"species": "ore", "fragments": 3, "min_radius": 0.04}),
])
def test_the_dict_round_trips(path, keys):
    scene = _load(path, **keys)
    d = scene.to_dict()
    assert d["breakage"]["fragments"] == list(scene.breakage.fragments)
    back = resolve(json.loads(json.dumps(d)))
    assert back == scene.config() and back.breakage == scene.breakage
    assert back.to_dict() == d


BAD = {
    "no model": ({"model": None}, "breakage.model"),
    "bad model": ({"model": "crush"}, "breakage.model"),
    "no min_radius": ({"min_radius": None}, "breakage.min_radius"),
    "min_radius zero": ({"min_radius": 0.0}, "breakage.min_radius"),
    "min_radius at the largest grain": ({"min_radius": 0.11}, "breakage.min_radius"),
    "check_interval zero": ({"check_interval": 0.0}, "breakage.check_interval"),
    "capacity below 1": ({"capacity": 0.5}, "breakage.capacity"),
    "bad energy": ({"model": "energy", "energy": "kinetic"}, "breakage.energy"),
    "bad split": ({"split": "half"}, "breakage.split"),
    "damage not bool": ({"damage": 1}, "breakage.damage"),
    "one piece": ({"fragments": 1}, "breakage.fragments"),
    "too many pieces": ({"fragments": 33}, "breakage.fragments"),
    "fragments a float": ({"fragments": 2.5}, "breakage.fragments"),
    "fragments a bool": ({"fragments": True}, "breakage.fragments"),
    "one fraction": ({"fragments": [1.0]}, "breakage.fragments"),
    "fractions not summing to 1": ({"fragments": [0.5, 0.4]}, "breakage.fragments"),
    "zero fraction": ({"fragments": [0.5, 0.0, 0.5]}, "breakage.fragments[1]"),
    "string fraction": ({"fragments": [0.5, "x"]}, "breakage.fragments[1]"),
    "species without species": ({"species": "ore"}, "breakage.species"),
    "unknown key": ({"fragment": 3}, "breakage.fragment"),
    # Pieces of 0.005 cm have a contact time of 1.6e-5 s: beyond dt = 5e-6 s's bound.
    "pieces too light for dt": ({"min_radius": 0.005}, "integrator.dt"),
}


@pytest.mark.parametrize("keys, where", BAD.values(), ids=BAD.keys())
def test_bad_breakage_is_one_line_naming_the_key(keys, where):
    with pytest.raises(SceneError) as err:
        _load(**keys)
    assert err.value.key == where and "\n" not in str(err.value)


def test_species_checks():
    with pytest.raises(SceneError, match="unknown species 'rock'; valid: ball, ore") as err:
        _load(BALLS, species="rock")
    assert err.value.key == "breakage.species"
    # The largest grain that may break decides: the ore's 0.11 cm, not the balls' 0.3 cm.
    with pytest.raises(SceneError, match="every piece would be a fine"):
        _load(BALLS, species="ore", min_radius=0.2)
    assert _load(BALLS, min_radius=0.2).breakage.species is None  # balls may break


def test_min_radius_above_the_smallest_piece_is_fine():
    # Pieces of the largest grain (0.11 cm) in 8: 0.039 cm, below min_radius: fines.
    assert _load(fragments=8, min_radius=0.05).breakage.min_radius == 0.05


def test_the_table_must_be_a_table():
    with pytest.raises(SceneError, match="expected a table") as err:
        load_scene(SMALL, overrides={"breakage": 3})
    assert err.value.key == "breakage"


def test_pieces_that_fit_only_below_half_size_are_refused(monkeypatch):
    import tmill.scene.breakage as breakage

    # Real fractions of up to 32 pieces fit at 0.65 or more (equal ones at 0.7 or more), so the
    # check is tested with a placement that reports less.
    assert placement_factor((0.96, 0.02, 0.02)) > 0.8
    monkeypatch.setattr(breakage, "placement_factor", lambda f: 0.45)
    with pytest.raises(SceneError, match=r"only at 0\.450 of their size") as err:
        _load(fragments=[0.96, 0.02, 0.02])
    assert err.value.key == "breakage.fragments"


def test_the_cli_refuses_a_bad_table_with_one_line(tmp_path, capsys):
    scene = tmp_path / "bad.toml"
    scene.write_text(f'extends = "{SMALL}"\n[breakage]\nmodel = "weibull"\nmin_radius = 0.02\n'
                     "fragments = [0.5, 0.4]\n")
    out = tmp_path / "bad.h5"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    err = [ln for ln in err if not ln.startswith("[Taichi]")]
    assert len(err) == 1 and "breakage.fragments" in err[0] and "sum" in err[0], err
    assert not out.exists()


def test_the_json_schema_has_the_table():
    jsonschema = pytest.importorskip("jsonschema")
    from tmill.scene.jsonschema import scene_schema

    check = jsonschema.Draft202012Validator(scene_schema())
    good = [{"model": "weibull", "min_radius": 0.02},
            {"model": "energy", "min_radius": 0.02, "fragments": [0.5, 0.3, 0.2]},
            {"model": "threshold", "min_radius": 0.02, "fragments": 4, "species": "ore"}]
    for table in good:
        assert not list(check.iter_errors({"breakage": table})), table
    bad = [{"min_radius": 0.02}, {"model": "crush", "min_radius": 0.02},
           {"model": "weibull", "min_radius": 0.02, "fragments": 1},
           {"model": "weibull", "min_radius": 0.02, "fragments": [0.5, -0.5]},
           {"model": "weibull", "min_radius": 0.02, "fragments": "two"}]
    for table in bad:
        assert list(check.iter_errors({"breakage": table})), table
