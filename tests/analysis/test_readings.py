"""The readings of the paper's rule that tmill makes choices about, each on a case with a known
answer: the |u × u| criterion, the maximal bond set, and P_i without the wall contacts (the last
through a synthetic run file, as ``tmill analyze`` and ``tmill paper --variants`` read it)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import dense_bed, row_frame, write_run
from tmill.analysis.chains import ForceChains, label_chains
from tmill.analysis.linking import aligned, maximal_bonds
from tmill.analysis.pressure import grain_pressure
from tmill.analysis.statistics import RunStatistics
from tmill.frame import Contacts

R = 0.1  # cm
GAP = 1.9 * R  # centre distance of compressed neighbours (cm)


def polyline(*turns_deg: float) -> np.ndarray:
    """Centres of grains GAP apart, starting along +x, turning by each angle (degrees) in turn."""
    pos, heading = [np.zeros(2)], 0.0
    for turn in (0.0, *turns_deg):
        heading += math.radians(turn)
        pos.append(pos[-1] + GAP * np.array([math.cos(heading), math.sin(heading)]))
    return np.array(pos)


def path_pairs(n: int) -> np.ndarray:
    return np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)


def chains_of(fc: ForceChains) -> list[list[int]]:
    return [m.tolist() for m in fc.members]


@pytest.mark.parametrize(
    "turn, collinear, cross",
    [
        (20.0, [[0, 1, 2]], [[0, 1, 2]]),  # straight enough for every reading
        (40.0, [[0, 1]], [[0, 1, 2]]),  # cos 40° = 0.77 fails ≤ −0.85; sin 40° = 0.64 < 0.85
        (70.0, [[0, 1]], [[0, 1]]),  # sin 70° = 0.94: too bent for the cross reading too
    ],
)
def test_cross_reading_allows_bends_up_to_58_degrees(turn, collinear, cross):
    pos = polyline(turn)
    args = (pos, np.full(3, R), np.full(3, 2000.0), path_pairs(3))
    assert chains_of(ForceChains().compute(*args)) == collinear
    assert chains_of(ForceChains(criterion="cross").compute(*args)) == cross


def test_cross_reading_also_accepts_a_folded_triple():
    # Grain 0 with partners 1 and 2 at 50° to each other, on one side of it: |sin 50°| = 0.77.
    pos = np.array([[0.0, 0.0], [GAP, 0.0],
                    [GAP * math.cos(math.radians(50)), GAP * math.sin(math.radians(50))]])
    args = (pos, np.full(3, R), np.full(3, 2000.0), np.array([[0, 1], [0, 2]]))
    assert ForceChains(criterion="cross").compute(*args).bonds.tolist() == [[0, 1], [0, 2]]
    assert ForceChains().compute(*args).bonds.tolist() == [[0, 1]]  # collinear: one bond
    assert aligned((1.0, 0.0), (-1.0, 0.0), 0.85, "cross")
    assert not aligned((1.0, 0.0), (0.0, 1.0), 0.85, "cross")


def t_junction() -> tuple[np.ndarray, ...]:
    """A row 0–1–2 along x; grain 3 on top of 1 (a bond of 1 at 90°), grain 4 right of 3 (a
    bend of 90° at 3). Contact forces (dyn): the row 3000, 1–3 2000, 3–4 1000."""
    pos = np.array([[-GAP, 0.0], [0.0, 0.0], [GAP, 0.0], [0.0, GAP], [GAP, GAP]])
    pairs = np.array([[0, 1], [1, 2], [1, 3], [3, 4]])
    fn = np.array([3000.0, 3000.0, 2000.0, 1000.0])
    return pos, np.full(5, R), np.full(5, 5000.0), pairs, fn


def test_maximal_reading_keeps_the_grains_that_mutual_links_leave_out():
    pos, rad, p, pairs, fn = t_junction()
    # Mutual links: 1 pairs 0 with 2; 3 links to its strongest partner, 1, which does not link
    # back; 4 links to 3, which does not link back: 3 and 4 are in no chain.
    mutual = ForceChains().compute(pos, rad, p, pairs, fn=fn)
    assert chains_of(mutual) == [[0, 1, 2]]
    # Maximal: 0–1 and 1–2 first (strongest), 1–3 refused (1 is full), 3–4 taken.
    maximal = ForceChains(linking="maximal").compute(pos, rad, p, pairs, fn=fn)
    assert chains_of(maximal) == [[0, 1, 2], [3, 4]]
    assert maximal.bonds.tolist() == [[0, 1], [1, 2], [3, 4]]
    assert maximal.links[1].tolist() == [0, 2] and maximal.links[3].tolist() == [4, -1]


def test_maximal_reading_takes_the_strongest_contacts_first():
    pos, rad, p, pairs, _ = t_junction()
    # 1–3 strongest: it is 1's first bond; 1–2 and 0–1 are at 90° to it at 1, and 3–4 at 90° to
    # it at 3: all refused, one chain of two.
    fn = np.array([1000.0, 1500.0, 3000.0, 500.0])
    got = label_chains(pos, rad, p, pairs, fn=fn, linking="maximal")
    assert got.tolist() == [-1, 0, -1, 0, -1]
    # a = 0 accepts a bend of 90°: 1–3, then 1–2 (1 is full now), 0–1 refused, 3–4 taken.
    fc = ForceChains(alignment=0.0, linking="maximal").compute(pos, rad, p, pairs, fn=fn)
    assert fc.bonds.tolist() == [[1, 2], [1, 3], [3, 4]]
    assert chains_of(fc) == [[1, 2, 3, 4]]


def takes(fc: ForceChains, pos: np.ndarray, k: int, other: int) -> bool:
    """Could grain k take a bond to ``other`` besides the bonds ``fc`` gave it (collinear, 0.85)?"""
    first, second = fc.links[k].tolist()
    if first < 0 or second >= 0:
        return first < 0
    u, v = pos[first] - pos[k], pos[other] - pos[k]
    return bool(u @ v / np.linalg.norm(u) / np.linalg.norm(v) <= -0.85)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_maximal_bonds_cannot_be_extended(seed):
    pos, rad, p, pairs, fn = dense_bed(12, seed)
    strong = p > 1000.0
    fc = ForceChains(linking="maximal").compute(pos, rad, p, pairs, fn=fn)
    bonded = {tuple(b) for b in fc.bonds.tolist()}
    assert np.bincount(fc.bonds.ravel(), minlength=len(p)).max() <= 2
    for a, b in np.sort(pairs, axis=1).tolist():
        if strong[a] and strong[b] and (a, b) not in bonded:
            assert not (takes(fc, pos, a, b) and takes(fc, pos, b, a)), (a, b)
    # More strong grains are in a chain than with the mutual links.
    mutual = ForceChains().compute(pos, rad, p, pairs, fn=fn)
    assert (fc.labels >= 0).sum() > (mutual.labels >= 0).sum()


def test_maximal_bonds_of_nothing():
    bonds, links = maximal_bonds(np.zeros((2, 2)), np.zeros(2), np.zeros(0, np.int64),
                                 np.zeros(0, np.int64), None, 0.85, "collinear")
    assert bonds.shape == (0, 2) and links.tolist() == [[-1, -1], [-1, -1]]


def test_grain_pressure_without_the_walls():
    c = Contacts(i=np.array([0, 0, 1, 2, 2], np.int32), j=np.array([1, -1, 2, -1, -3], np.int32),
                 fn=np.array([10.0, 4.0, 20.0, 1.0, 2.0]), ft=np.zeros(5))
    recorded = np.array([14.0, 30.0, 23.0])  # the engine's sums, the drum and a plane included
    assert grain_pressure(recorded, c).tolist() == [14.0, 30.0, 23.0]
    assert grain_pressure(recorded, c, walls=False).tolist() == [10.0, 30.0, 20.0]


def test_pressure_without_walls_through_a_run_file(tmp_path):
    # A row of five strong grains (P = 1500 … 1200 dyn); grain 4 touches the drum three times
    # (100 dyn each, helpers.contacts_of): without the walls it has 900 dyn, is not strong,
    # and the chain loses it.
    frames = [{**row_frame(), "wall": (4, 4, 4)} for _ in range(3)]
    path = write_run(tmp_path / "walls.h5", frames, np.full(5, 0.1))
    with_walls = RunStatistics().compute(path).summary()
    without = RunStatistics(pressure_walls=False).compute(path).summary()
    assert with_walls["pressure_walls"] is True and without["pressure_walls"] is False
    assert with_walls["chain_length_max"] == 5 and without["chain_length_max"] == 4
    assert with_walls["pressure_fraction_above"]["1000"] == 1.0
    assert without["pressure_fraction_above"]["1000"] == pytest.approx(0.8)
    assert without["pressure_mean"] == pytest.approx(with_walls["pressure_mean"] - 300.0 / 5)


def junction_run(path):
    """A run of three frames of :func:`t_junction` (grain 4 also on the drum, 100 dyn)."""
    pos, rad, p, pairs, fn = t_junction()
    frame = {"position": pos - [0.0, 3.0], "pressure": p, "pairs": pairs, "fn": fn,
             "wall": (4,)}
    return write_run(path, [frame] * 3, rad)


@pytest.mark.parametrize(
    "rule, lengths",
    [
        ({}, {3: 1.0}),  # mutual links: 3 and 4 left out
        ({"linking": "maximal"}, {3: 1.0, 2: 1.0}),  # 3–4 joins as a chain of two
    ],
)
def test_chain_readings_through_a_run_file(tmp_path, rule, lengths):
    stats = RunStatistics(**rule).compute(junction_run(tmp_path / "t.h5"))
    t = stats.length_table
    got = {int(L): float(f) for L, f in zip(t["L"], t["per_frame"], strict=True) if f > 0}
    assert got == lengths
    assert stats.summary()["chain_rule"]["linking"] == rule.get("linking", "mutual")


@pytest.mark.parametrize("criterion, lengths", [("collinear", {2: 1.0}), ("cross", {3: 1.0})])
def test_cross_reading_through_a_run_file(tmp_path, criterion, lengths):
    frame = {"position": polyline(40.0) - [0.0, 3.0], "pressure": np.full(3, 2000.0),
             "pairs": path_pairs(3), "fn": [1000.0, 1000.0]}
    path = write_run(tmp_path / "bend.h5", [frame] * 2, np.full(3, R))
    t = RunStatistics(criterion=criterion).compute(path).length_table
    assert {int(L): float(f) for L, f in zip(t["L"], t["per_frame"], strict=True) if f} == lengths


def test_analyze_cli_takes_the_readings(tmp_path):
    import json

    from tmill.cli import main

    path = junction_run(tmp_path / "t.h5")
    out = tmp_path / "s.json"
    assert main(["analyze", str(path), "--quiet", "--summary", str(out), "--linking", "maximal",
                 "--criterion", "cross", "--no-pressure-walls"]) == 0
    s = json.loads(out.read_text())
    assert s["chain_rule"] == {"threshold": 1000.0, "alignment": 0.85, "criterion": "cross",
                               "linking": "maximal"}
    assert s["pressure_walls"] is False and s["chain_length_max"] == 3
    assert s["pressure_mean"] == pytest.approx(5000.0 - 100.0 / 5)
