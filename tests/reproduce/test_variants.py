"""``tmill paper --variants``: the option parses, the sphere runs' scene is the paper's with
another mass model, and the table comes out of synthetic run files (no engine, no figures)."""

from __future__ import annotations

import numpy as np

from helpers import SCENES, row_frame, write_run
from tmill.reproduce.claims import FAILS
from tmill.reproduce.variants import (
    MASS_OVERRIDES,
    VARIANTS,
    Variant,
    analyse_variants,
    extra_runs,
    variants_table,
    write_variants,
)


def test_cli_option_reaches_run_paper(monkeypatch, tmp_path):
    import tmill.reproduce.paper as paper
    from tmill.cli import main

    seen = {}

    def fake_run_paper(**kwargs):
        seen.update(kwargs)
        report = tmp_path / "report.md"
        report.write_text("report\n")
        return report

    monkeypatch.setattr(paper, "run_paper", fake_run_paper)
    assert main(["paper", "--variants", "--reuse", "--out", str(tmp_path), "--quiet"]) == 0
    assert seen["variants"] is True and seen["reuse"] is True
    assert main(["paper", "--out", str(tmp_path), "--quiet"]) == 0
    assert seen["variants"] is False


def test_sphere_runs_resolve_contacts_as_the_disc_default_does():
    from tmill.scene import load_scene

    disc = load_scene(SCENES / "mill-omega10.toml")
    sphere = load_scene(SCENES / "mill-omega10.toml", overrides=dict(MASS_OVERRIDES["sphere"]))
    assert sphere.grains.mass_model == "sphere" and np.array_equal(sphere.radius, disc.radius)
    # The scene loaded, so dt is within gear5's bound; and contacts stay resolved (14.2 steps,
    # the disc default's 22.0).
    assert disc.contact_time() / disc.dt > 20 and sphere.contact_time() / sphere.dt > 12
    assert extra_runs(VARIANTS) == [("-sphere", dict(MASS_OVERRIDES["sphere"]))]


def synthetic_runs(folder, suffix=""):
    """Three 'regimes' (Ω = 2, 10, 19 rad/s) of a row of five strong grains, grain 4 on the
    drum: P_i 1200 dyn with the wall, 900 without."""
    folder.mkdir(exist_ok=True)
    paths = []
    for tag, omega in (("02", 2.0), ("10", 10.0), ("19", 19.0)):
        frames = [{**row_frame(), "wall": (4, 4, 4)} for _ in range(3)]
        paths.append(write_run(folder / f"mill-omega{tag}{suffix}.h5", frames, np.full(5, 0.1),
                               omega=omega))
    return paths


def test_table_from_synthetic_runs(tmp_path):
    runs = synthetic_runs(tmp_path / "runs")
    synthetic_runs(tmp_path / "runs", "-sphere")
    chosen = [v for v in VARIANTS if v.key in ("defaults", "no-walls", "maximal-cross", "sphere")]
    results = analyse_variants(chosen, runs, tmp_path)
    by_key = {r.variant.key: r for r in results}
    # The wall option reaches the analysis: the row loses grain 4 without the walls.
    assert by_key["defaults"].summaries[0]["chain_length_max"] == 5
    assert by_key["no-walls"].summaries[0]["chain_length_max"] == 4
    assert by_key["maximal-cross"].summaries[0]["chain_rule"]["linking"] == "maximal"
    assert by_key["sphere"].run_files[0].name == "mill-omega02-sphere.h5"
    assert (tmp_path / "summaries" / "variants" / "no-walls" / "mill-omega19.json").exists()
    # Two of five grains above 3000 dyn in every regime: "fewer at 19 rad/s" does not hold.
    assert len(by_key["defaults"].claims) == 5 and by_key["defaults"].claims[3].verdict == FAILS
    table = variants_table(results)
    assert len(table) == 2 + len(chosen)
    assert table[0].count("|") == 2 + 5 + 1  # choice, five claims, strong grains in no chain
    assert all(row.replace("\\|", "").count("|") == 8 for row in table[2:])  # |u × u| escaped
    assert "P_i without the walls (pressure_walls = false)" in table[3]
    assert "sphere masses (grains.mass_model = sphere)" in table[4]
    assert "**does not hold** (borderline): 40.0 / 40.0 / 40.0 %" in table[2]
    md = write_variants(tmp_path / "variants.md", results, {"runs (wall)": 7.0, "total": 12.0},
                        "tmill paper --variants")
    text = md.read_text()
    assert "`tmill paper --variants`: 12 s in all (0.2 min); runs (wall) 7 s." in text
    assert "What each choice reads" in text


def test_a_variant_names_what_it_changes():
    from tmill.analysis.rule import ChainRule

    v = Variant("x", "x", "x", rule=ChainRule(criterion="cross", linking="maximal"),
                pressure_walls=False, mass_model="sphere")
    assert v.changes() == ("criterion = cross, linking = maximal, pressure_walls = false, "
                           "grains.mass_model = sphere")
    assert VARIANTS[0].changes() == "none"
