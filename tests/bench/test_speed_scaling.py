"""``tmill bench``'s drum sizing: equal fill, and Ω √D constant when scaled at the Froude number;
the quick preparation's bed (no Taichi, no stepping)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tmill.bench import prepare, speed


@pytest.mark.parametrize("n", [800, 3200, 100_000, 1_000_000])
def test_drum_size_froude_keeps_omega_sqrt_d(n):
    d, om = speed.drum_size(n, "froude")
    assert d == pytest.approx(8.0 * math.sqrt(n / 800))
    assert om * math.sqrt(d) == pytest.approx(10.0 * math.sqrt(8.0))
    assert om ** 2 * d / (2 * 981.0) == pytest.approx(100.0 * 8.0 / (2 * 981.0))
    assert speed.drum_size(n, "omega") == (pytest.approx(d), 10.0)


def test_bench_scene_froude_sets_omega_and_spinup_turns():
    sc = speed.bench_scene(3200, scaling="froude")
    assert sc.mill.diameter == pytest.approx(16.0)
    assert sc.mill.omega * math.sqrt(sc.mill.diameter) == pytest.approx(10.0 * math.sqrt(8.0))
    assert speed.froude(sc) == pytest.approx(speed.froude(speed.bench_scene(800)))
    # the same number of turns of spin-up as the paper's drum
    assert sc.mill.omega * sc.run.spinup_time == pytest.approx(10.0 * 0.3)
    om = speed.bench_scene(3200)  # constant Ω: unchanged
    assert om.mill.omega == 10.0 and om.run.spinup_time == 0.3
    # N = 800: both scalings are the paper's drum, the same scene
    from tmill.engine.simulation import scene_digest

    assert scene_digest(speed.bench_scene(800, scaling="froude")) == \
        scene_digest(speed.bench_scene(800))
    with pytest.raises(ValueError):
        speed.drum_size(800, "rpm")


def test_resolve_prep():
    assert speed.resolve_prep(800) == "full" and speed.resolve_prep(100_000) == "quick"
    assert speed.resolve_prep(800, "quick") == "quick"


def test_bed_positions_fill_the_bottom_tilted_without_leaving_the_drum():
    rng = np.random.default_rng(3)
    # a square-lattice "patch" standing in for the settled one
    xs, ys = np.meshgrid(np.arange(0.11, prepare.PATCH_WIDTH, 0.22), np.arange(0.11, 4.4, 0.22))
    patch = (np.stack([xs.ravel(), ys.ravel()], axis=1), np.full(xs.size, 0.11), 4.4)
    rad = rng.uniform(0.05, 0.11, 300)
    pos = prepare.bed_positions(rad, 4.0, 31.0, patch, rng)
    assert np.all(np.hypot(pos[:, 0], pos[:, 1]) + rad <= 4.0)
    assert len(np.unique(pos, axis=0)) == 300
    m = rad ** 2
    angle = math.degrees(math.atan2(m @ pos[:, 0], -(m @ pos[:, 1])))
    assert angle == pytest.approx(31.0, abs=4.0)


def test_interleaved_rounds_alternate_their_order():
    calls = []
    runs = [lambda k=k: (calls.append(k), (float(k), 0.0))[1] for k in range(3)]
    out = speed.interleaved(runs, 3)
    assert calls == [0, 1, 2, 2, 1, 0, 0, 1, 2]
    assert out == [[(0.0, 0.0)] * 3, [(1.0, 0.0)] * 3, [(2.0, 0.0)] * 3]


def test_relative_cost_is_the_median_of_same_round_ratios():
    # A slow spell in round 1 doubles both sizes' times: the per-round ratio ignores it, a
    # ratio of the two medians would not (the larger size's median is from a slow round).
    small = [(1.0, 0.0), (2.0, 0.0), (1.0, 0.0)]
    large = [(300.0, 0.0), (600.0, 0.0), (600.0, 0.0)]
    first, second = speed.relative_cost([small, large], [100, 100 * 100])
    assert first == 1.0
    assert second == pytest.approx(3.0)  # per round 3, 3, 6
