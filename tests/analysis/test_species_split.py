"""Statistics and maps split by species (RunStatistics(by_species=True), tmill analyze
--by-species) on a synthetic two-species run with known answers."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from helpers import row_frame, write_run
from tmill.analysis.statistics import RunStatistics
from tmill.cli import main

RADIUS = np.full(5, 0.1)
#: Grains 0, 1 are "ball", 2, 3, 4 "ore". Row pressures 1500, 2500, P, 3500, 1200 dyn with
#: P = 5000 in even frames (one chain of all five) and 800 in odd ones (grain 2 leaves the
#: chains: {0, 1}, all ball, and {3, 4}, all ore).
SPECIES = np.array([0, 0, 1, 1, 1])


@pytest.fixture
def run(tmp_path):
    frames = [row_frame(5000.0 if k % 2 == 0 else 800.0) for k in range(20)]
    return write_run(tmp_path / "two.h5", frames, RADIUS, species=SPECIES)


def test_pressures_and_chains_split_by_species(run):
    st = RunStatistics(by_species=True).compute(run)
    s = st.summary()
    ball, ore = s["species"]["ball"], s["species"]["ore"]
    assert (ball["index"], ball["grains"], ball["grain_frames"]) == (0, 2, 40)
    assert (ore["index"], ore["grains"], ore["grain_frames"]) == (1, 3, 60)
    assert ball["pressure_mean"] == pytest.approx(2000.0)
    assert ore["pressure_mean"] == pytest.approx((3500 + 1200 + (5000 + 800) / 2) / 3)
    # Weighted by grain-frames, the species' means give the run's.
    assert (40 * ball["pressure_mean"] + 60 * ore["pressure_mean"]) / 100 == pytest.approx(
        s["pressure_mean"])
    assert ball["fraction_above"] == pytest.approx(
        {"1000": 1.0, "2000": 0.5, "3000": 0.0, "5000": 0.0})
    assert ore["fraction_above"] == pytest.approx(
        {"1000": 5 / 6, "2000": 0.5, "3000": 0.5, "5000": 0.0})
    assert ball["chain_fraction"] == 1.0 and ore["chain_fraction"] == pytest.approx(5 / 6)
    assert ball["chain_pressure_mean"] == pytest.approx(2000.0)
    assert ore["chain_pressure_mean"] == pytest.approx((10 * 9700 + 10 * 4700) / 50)
    # 30 chains: each species is in the even frames' chain and in one of the odd frames' two.
    assert ball["chains_with"] == ore["chains_with"] == pytest.approx(2 / 3)
    assert [r.name for r in st.species.results] == ["ball", "ore"]


def test_species_maps_add_up_to_the_run_maps(run):
    st = RunStatistics(by_species=True, bins=20).compute(run)
    maps = st.species.maps
    assert set(maps) == {"ball", "ore"}
    for kind in ("samples_chain", "samples_nonchain"):
        total = getattr(maps["ball"], kind) + getattr(maps["ore"], kind)
        np.testing.assert_array_equal(total, getattr(st.maps, kind))
    assert maps["ball"].samples_nonchain.sum() == 0  # ball grains are always in a chain
    assert maps["ore"].samples_nonchain.sum() == 10  # grain 2 in the odd frames


def test_without_by_species_nothing_changes(run):
    plain = RunStatistics().compute(run)
    split = RunStatistics(by_species=True).compute(run)
    s = split.summary()
    assert s.pop("species") and s == plain.summary()
    assert plain.species is None and set(plain.tables()) < set(split.tables())


def test_a_run_of_one_material_is_one_species(tmp_path):
    path = write_run(tmp_path / "one.h5", [row_frame()] * 3, RADIUS)
    s = RunStatistics(by_species=True).compute(path).summary()
    assert list(s["species"]) == ["grains"]
    assert s["species"]["grains"]["pressure_mean"] == pytest.approx(s["pressure_mean"])


def test_analyze_by_species_writes_the_split(run, tmp_path, capsys):
    summary, out = tmp_path / "s.json", tmp_path / "csv"
    rc = main(["analyze", str(run), "--by-species", "--summary", str(summary), "--csv", str(out)])
    text = capsys.readouterr().out
    assert rc == 0 and "species ball" in text and "species ore" in text
    assert set(json.loads(summary.read_text())["species"]) == {"ball", "ore"}
    with open(out / "species.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["name"] for r in rows] == ["ball", "ore"]
    assert float(rows[0]["pressure_mean_dyn"]) == pytest.approx(2000.0)
    with open(out / "species_maps.csv") as fh:
        cells = list(csv.DictReader(fh))
    assert len(cells) == 2 * 40 * 40 and {c["name"] for c in cells} == {"ball", "ore"}
    # A second run refuses to overwrite the species tables too, before analysing.
    for p in out.iterdir():
        if p.name != "species.csv":
            p.unlink()
    assert main(["analyze", str(run), "--by-species", "--csv", str(out), "--quiet"]) == 2
    assert "species.csv" in capsys.readouterr().err
