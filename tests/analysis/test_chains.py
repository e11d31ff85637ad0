"""Force-chain labelling: synthetic configurations, invariances, and the three rules on random
dense packings (hypothesis), checked against a plain-Python reference of the documented rule."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from helpers import dense_bed
from tmill.analysis.chains import (
    PAPER_RULE,
    ChainRule,
    ForceChains,
    connected_components,
    label_chains,
)
from tmill.frame import Contacts, Frame

R = 0.1  # cm, grain radius of the hand-made rows
GAP = 1.9 * R  # centre distance: overlapping (compressed) neighbours


def row(n: int = 5, kink_deg: float = 0.0, at: int = 2) -> np.ndarray:
    """(n, 2) centres of a straight row along x, bent by ``kink_deg`` at grain ``at``."""
    pos = np.zeros((n, 2))
    direction = np.array([1.0, 0.0])
    for k in range(1, n):
        if k == at + 1:
            a = math.radians(kink_deg)
            direction = np.array([math.cos(a), math.sin(a)])
        pos[k] = pos[k - 1] + GAP * direction
    return pos


def chain_pairs(n: int) -> np.ndarray:
    return np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)


# ---------------------------------------------------------------------------------------------
# A plain-Python reference of the rule in docs/analysis.md (loops, dicts, a classic union-find).
# ---------------------------------------------------------------------------------------------


def reference_labels(pos, p, pairs, fn, threshold, alignment, criterion):
    n = len(p)
    strong = [bool(x > threshold) for x in p]
    partners: dict[int, dict[int, float]] = {k: {} for k in range(n)}
    for m, (a, b) in enumerate(pairs):
        a, b = int(min(a, b)), int(max(a, b))
        if a == b or not (strong[a] and strong[b]):
            continue
        for k, q in ((a, b), (b, a)):
            w = float(fn[m]) if fn is not None else float(p[q])
            partners[k][q] = max(w, partners[k].get(q, -math.inf))
    links: dict[int, set[int]] = {}
    for k in range(n):
        nb = sorted(partners[k])
        if not nb:
            continue
        u = {}
        for q in nb:
            d = pos[q] - pos[k]
            dist = np.hypot(d[0], d[1])
            u[q] = (d[0] / dist, d[1] / dist)
        best, best_score = None, math.inf
        for x in range(len(nb)):
            for y in range(x + 1, len(nb)):
                i, j = nb[x], nb[y]
                dot = u[i][0] * u[j][0] + u[i][1] * u[j][1]
                cross = u[i][0] * u[j][1] - u[i][1] * u[j][0]
                if criterion == "collinear":
                    ok, score = dot <= -alignment, dot
                elif criterion == "cross":
                    ok, score = abs(cross) < alignment, abs(cross)
                else:
                    ok, score = abs(dot) < alignment, abs(dot)
                if ok and score < best_score:
                    best, best_score = (i, j), score
        if best is not None:
            links[k] = set(best)
        else:
            top = nb[0]
            for q in nb[1:]:
                if partners[k][q] > partners[k][top]:
                    top = q
            links[k] = {top}
    bonds = sorted(
        (k, q) for k, ls in links.items() for q in ls if k < q and k in links.get(q, set())
    )
    parent = list(range(n))

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for a, b in bonds:
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    comps: dict[int, list[int]] = {}
    for k in sorted({g for bnd in bonds for g in bnd}):
        comps.setdefault(find(k), []).append(k)
    order = sorted(comps.values(), key=lambda c: (-len(c), min(c)))
    labels = np.full(n, -1)
    for lab, members in enumerate(order):
        labels[members] = lab
    return labels, np.array(bonds, dtype=np.int64).reshape(-1, 2)


def chain_sets(labels: np.ndarray) -> set[frozenset[int]]:
    return {frozenset(np.flatnonzero(labels == c).tolist()) for c in range(labels.max() + 1)}


# ---------------------------------------------------------------------------------------------
# Hand-made configurations
# ---------------------------------------------------------------------------------------------


def test_straight_row_of_five_is_one_chain():
    pos = row(5)
    fc = ForceChains().compute(pos, np.full(5, R), np.full(5, 2000.0), chain_pairs(5))
    assert fc.labels.tolist() == [0, 0, 0, 0, 0]
    assert fc.lengths.tolist() == [5]
    assert fc.n_chains == 1
    assert fc.bonds.tolist() == [[0, 1], [1, 2], [2, 3], [3, 4]]
    assert [m.tolist() for m in fc.members] == [[0, 1, 2, 3, 4]]


def test_kinked_row_splits_at_085_and_not_at_07():
    # A 40° bend: u·u = −cos 40° = −0.766, which fails ≤ −0.85 but passes ≤ −0.7.
    pos = row(5, kink_deg=40.0, at=2)
    p = np.full(5, 2000.0)
    strict = label_chains(pos, np.full(5, R), p, chain_pairs(5), alignment=0.85)
    loose = label_chains(pos, np.full(5, R), p, chain_pairs(5), alignment=0.7)
    assert len(chain_sets(strict)) == 2
    # Grain 2 (the bend) keeps its strongest partner; equal pressures: the smaller index, 1.
    assert chain_sets(strict) == {frozenset({0, 1, 2}), frozenset({3, 4})}
    assert strict.tolist() == [0, 0, 0, 1, 1]
    assert loose.tolist() == [0, 0, 0, 0, 0]


def test_kink_goes_to_the_stronger_side():
    pos = row(5, kink_deg=40.0, at=2)
    p = np.array([2000.0, 2000.0, 2000.0, 2500.0, 2000.0])
    labels = label_chains(pos, np.full(5, R), p, chain_pairs(5))
    assert chain_sets(labels) == {frozenset({0, 1}), frozenset({2, 3, 4})}
    # With fn the contact force decides, not the partner pressure.
    fn = np.array([1000.0, 1500.0, 900.0, 1000.0])
    labels = label_chains(pos, np.full(5, R), p, chain_pairs(5), fn=fn)
    assert chain_sets(labels) == {frozenset({0, 1, 2}), frozenset({3, 4})}


def test_weak_grain_splits_a_row():
    p = np.array([2000.0, 2000.0, 500.0, 2000.0, 2000.0])
    labels = label_chains(row(5), np.full(5, R), p, chain_pairs(5))
    # Two chains of length 2: the tie goes to the one holding the smaller grain index.
    assert labels.tolist() == [0, 0, -1, 1, 1]


def test_threshold_is_strict_and_lone_strong_grains_are_no_chain():
    p = np.array([1000.0, 1000.0 + 1e-9, 5000.0, 0.0, 5000.0])
    labels = label_chains(row(5), np.full(5, R), p, chain_pairs(5))
    assert labels.tolist() == [-1, 0, 0, -1, -1]


def test_printed_criterion_selects_bent_triples():
    pos = row(5, kink_deg=40.0, at=2)
    fc = ForceChains(criterion="printed").compute(pos, np.full(5, R), np.full(5, 2000.0),
                                                  chain_pairs(5))
    # |u·u| = 0.766 < 0.85 at the bend: grain 2 links to both; the straight interior grains 1 and
    # 3 (|u·u| = 1) link only to their strongest partner (the smaller index on ties): 1→0, 3→2.
    assert sorted(fc.links[2].tolist()) == [1, 3]
    assert fc.bonds.tolist() == [[0, 1], [2, 3]]
    assert fc.labels.tolist() == [0, 0, 1, 1, -1]


def test_ring_is_one_chain_with_as_many_bonds_as_grains():
    n = 12
    a = 2 * np.pi * np.arange(n) / n
    rr = GAP / (2 * np.sin(np.pi / n))
    pos = rr * np.stack([np.cos(a), np.sin(a)], axis=1)
    pairs = np.stack([np.arange(n), (np.arange(n) + 1) % n], axis=1)
    # Interior angle of a 12-gon: 150°, u·u = cos 150° = −0.866 ≤ −0.85.
    fc = ForceChains().compute(pos, np.full(n, R), np.full(n, 2000.0), pairs)
    assert fc.lengths.tolist() == [n]
    assert len(fc.bonds) == n


def test_wall_contacts_count_only_in_pressure():
    pos = row(3)
    contacts = Contacts(
        i=np.array([0, 0, 1, 2], dtype=np.int32), j=np.array([-1, 1, 2, -1], dtype=np.int32),
        fn=np.array([5000.0, 800.0, 900.0, 5000.0]), ft=np.zeros(4),
    )
    frame = Frame(step=0, time=0.0, position=pos, radius=np.full(3, R),
                  pressure=np.array([5800.0, 1700.0, 5900.0]), contacts=contacts)
    fc = ForceChains().compute_frame(frame)
    assert fc.labels.tolist() == [0, 0, 0]
    assert fc.bonds.tolist() == [[0, 1], [1, 2]]


def test_duplicate_and_reversed_pairs_do_not_change_the_result():
    pos, rad, p, pairs, fn = dense_bed(10, seed=3)
    base = label_chains(pos, rad, p, pairs, fn=fn)
    messy = np.concatenate([pairs[:, ::-1], pairs[:20], [[4, 4]]])
    fn2 = np.concatenate([fn, fn[:20] * 0.5, [1e9]])
    assert np.array_equal(label_chains(pos, rad, p, messy, fn=fn2), base)


def test_empty_and_degenerate_inputs():
    z = np.zeros((0, 2))
    assert label_chains(z, np.zeros(0), np.zeros(0), np.zeros((0, 2), int)).shape == (0,)
    lab = label_chains(row(3), np.full(3, R), np.full(3, 2000.0), np.zeros((0, 2), int))
    assert lab.tolist() == [-1, -1, -1]
    fc = ForceChains().compute(row(3), np.full(3, R), np.full(3, 10.0), chain_pairs(3))
    assert fc.n_chains == 0 and fc.members == [] and fc.bonds.shape == (0, 2)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"pairs": np.array([[0, 7]])}, "index grains"),
        ({"pairs": np.array([[0, -1]])}, "index grains"),
        ({"pairs": np.array([0.0, 1.0])}, "integer"),
        ({"pressure": np.zeros(4)}, "position must be"),
        ({"fn": np.zeros(3)}, "fn must be"),
    ],
)
def test_bad_inputs_raise_value_error(kwargs, match):
    args = {"position": row(5), "radius": np.full(5, R), "pressure": np.full(5, 2000.0),
            "pairs": chain_pairs(5)}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        label_chains(**args)


def test_bad_settings_raise_value_error():
    with pytest.raises(ValueError, match="criterion"):
        ForceChains(criterion="straight")
    with pytest.raises(ValueError, match="alignment"):
        ForceChains(alignment=1.5)
    with pytest.raises(AttributeError, match="compute"):
        ForceChains().labels  # noqa: B018
    with pytest.raises(ValueError, match="criterion"):
        ChainRule(criterion="straight")
    with pytest.raises(ValueError, match="linking"):
        ChainRule(linking="greedy")


def test_one_rule_gives_every_default():
    # The paper's rule is stated once (PAPER_RULE); the labeller, the statistics, the figures and
    # the command-line options all take their defaults from it.
    import argparse
    import inspect

    from tmill.analysis.figures import figure1
    from tmill.analysis.statistics import RunStatistics
    from tmill.commands.analyze import add_chain_options

    assert PAPER_RULE == ChainRule(1000.0, 0.85, "collinear", "mutual")
    assert ForceChains().rule == PAPER_RULE
    assert ForceChains.of(PAPER_RULE).rule == PAPER_RULE
    assert RunStatistics().rule == PAPER_RULE
    assert inspect.signature(figure1).parameters["rule"].default is PAPER_RULE
    parser = argparse.ArgumentParser()
    add_chain_options(parser)
    args = parser.parse_args([])
    assert ChainRule(args.threshold, args.alignment, args.criterion, args.linking) == PAPER_RULE
    assert args.pressure_walls is True
    other = ChainRule(2000, 0.9, "printed", "maximal")
    assert ForceChains.of(other).rule == other and other.as_dict() == {
        "threshold": 2000.0, "alignment": 0.9, "criterion": "printed", "linking": "maximal"}


# ---------------------------------------------------------------------------------------------
# Invariances
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_invariant_under_rotation_translation_and_relabelling(seed):
    pos, rad, p, pairs, fn = dense_bed(14, seed)
    base = label_chains(pos, rad, p, pairs, fn=fn)
    assert base.max() >= 5  # the configuration has chains to compare
    rng = np.random.default_rng(seed + 100)
    a = rng.uniform(0, 2 * np.pi)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    moved = pos @ rot.T + rng.uniform(-50, 50, 2)
    assert np.array_equal(label_chains(moved, rad, p, pairs, fn=fn), base)
    # Relabel grains and shuffle the contact rows: the same grains form the same chains; labels
    # agree up to the order of equal-length chains (ties go by the smallest index, which moved).
    perm = rng.permutation(len(p))
    inv = np.argsort(perm)  # new index of old grain k is inv[k]
    rows = rng.permutation(len(pairs))
    new_pairs = inv[pairs[rows]]
    lab = label_chains(pos[perm], rad[perm], p[perm], new_pairs, fn=fn[rows])
    back = lab[inv]
    assert chain_sets(back) == chain_sets(base)
    # Canonical: the label sequence by length is the same, and each chain keeps one label.
    assert np.array_equal(np.bincount(back[back >= 0]), np.bincount(base[base >= 0]))
    for c in range(base.max() + 1):
        assert len(np.unique(back[base == c])) == 1


# ---------------------------------------------------------------------------------------------
# Random dense packings: the three rules, ≤ 2 bonds, and the reference rule exactly
# ---------------------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    n_side=st.integers(2, 11),
    seed=st.integers(0, 2**31 - 1),
    jitter=st.floats(0.0, 0.03),
    threshold=st.sampled_from([0.0, 500.0, 1000.0, 1500.0]),
    alignment=st.floats(0.0, 1.0),
    criterion=st.sampled_from(["collinear", "printed", "cross"]),
    use_fn=st.booleans(),
)
def test_random_packings_obey_the_three_rules(
    n_side, seed, jitter, threshold, alignment, criterion, use_fn
):
    pos, rad, p, pairs, fn = dense_bed(n_side, seed, jitter)
    fn = fn if use_fn else None
    fc = ForceChains(threshold, alignment, criterion).compute(pos, rad, p, pairs, fn=fn)
    labels, bonds = fc.labels, fc.bonds
    contact_set = {(int(min(a, b)), int(max(a, b))) for a, b in pairs}
    # Bonds are contacts inside one chain, i < j, at most two per grain.
    assert all(tuple(b) in contact_set for b in bonds.tolist())
    assert np.all(bonds[:, 0] < bonds[:, 1])
    assert np.all(labels[bonds[:, 0]] == labels[bonds[:, 1]])
    assert np.all(labels[bonds[:, 0]] >= 0)
    degree = np.bincount(bonds.ravel(), minlength=len(p))
    assert degree.max(initial=0) <= 2
    members = labels >= 0
    # Rule 1: every member is strong. Rule 2: every member touches another member (has a bond).
    assert np.all(p[members] > threshold)
    assert np.all(degree[members] >= 1) and np.all(degree[~members] == 0)
    # Rule 3: a member with two chain neighbours is aligned with them.
    for k in np.flatnonzero(degree == 2):
        i, j = [int(x) for x in bonds[(bonds == k).any(axis=1)].ravel() if x != k]
        ui = (pos[i] - pos[k]) / np.linalg.norm(pos[i] - pos[k])
        uj = (pos[j] - pos[k]) / np.linalg.norm(pos[j] - pos[k])
        dot = float(ui @ uj)
        if criterion == "collinear":
            assert dot <= -alignment + 1e-12  # 1e-12: rounding of a recomputed dot product
        elif criterion == "cross":
            assert abs(ui[0] * uj[1] - ui[1] * uj[0]) < alignment + 1e-12
        else:
            assert abs(dot) < alignment + 1e-12
    # Chains are connected components with L ≥ 2, canonical order.
    assert np.all(fc.lengths >= 2)
    assert np.all(np.diff(fc.lengths) <= 0)
    assert [len(m) for m in fc.members] == fc.lengths.tolist()
    firsts = [int(m[0]) for m in fc.members]
    for c in range(1, fc.n_chains):
        if fc.lengths[c] == fc.lengths[c - 1]:
            assert firsts[c] > firsts[c - 1]
    # And exactly the documented rule, as the plain-Python reference implements it.
    ref_labels, ref_bonds = reference_labels(pos, p, pairs, fn, threshold, alignment, criterion)
    assert np.array_equal(labels, ref_labels)
    assert np.array_equal(bonds, ref_bonds)


@settings(max_examples=80, deadline=None)
@given(
    n=st.integers(1, 60),
    edges=st.lists(st.tuples(st.integers(0, 59), st.integers(0, 59)), max_size=120),
)
def test_connected_components_match_a_classic_union_find(n, edges):
    e = np.array([(a % n, b % n) for a, b in edges], dtype=np.int64).reshape(-1, 2)
    roots = connected_components(n, e)
    parent = list(range(n))

    def find(x):
        while parent[x] != x:
            x = parent[x]
        return x

    for a, b in e.tolist():
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    assert roots.tolist() == [find(x) for x in range(n)]


def test_long_path_in_scrambled_order_is_one_component():
    # Worst case for label propagation: a 5000-node path whose indices are shuffled.
    rng = np.random.default_rng(0)
    order = rng.permutation(5000)
    edges = np.stack([order[:-1], order[1:]], axis=1)
    roots = connected_components(5000, edges)
    assert np.all(roots == 0)


def test_plot_returns_axes():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pos, rad, p, pairs, fn = dense_bed(6, seed=1)
    fc = ForceChains().compute(pos, rad, p, pairs, fn=fn)
    ax = fc.plot()
    assert ax.get_xlabel() == "x (cm)"
    fig, ax2 = plt.subplots()
    assert fc.plot(ax2) is ax2
    plt.close("all")
