"""Run statistics on synthetic run files with known answers, and the small fits."""

from __future__ import annotations

import json
import math
from pathlib import Path

import h5py
import numpy as np
import pytest

from helpers import G, row_frame, write_run
from tmill.analysis.maps import PressureMaps, close_pairs, stress_maximum
from tmill.analysis.statistics import (
    RunStatistics,
    block_sem,
    exponential_fit,
    linear_fit,
    open_run,
    spearman,
)
from tmill.errors import OutputError, RunFileError


def test_linear_fit_matches_numpy_polyfit():
    rng = np.random.default_rng(0)
    x = np.linspace(0, 10, 30)
    sigma = rng.uniform(0.5, 2.0, 30)
    y = 3.0 - 0.7 * x + rng.normal(0, sigma)
    fit = linear_fit(x, y, 1.0 / sigma ** 2)
    (b, a), cov = np.polyfit(x, y, 1, w=1.0 / sigma, cov="unscaled")
    assert fit["b"] == pytest.approx(b, rel=1e-10)
    assert fit["a"] == pytest.approx(a, rel=1e-10)
    assert fit["b_err"] == pytest.approx(math.sqrt(cov[0, 0]), rel=1e-10)
    assert fit["dof"] == 28


def test_exponential_fit_recovers_an_exact_decay_length():
    L = np.arange(2, 20)
    counts = 5000.0 * np.exp(-L / 2.5)
    fit = exponential_fit(L, counts, n_frames=100, min_count=3)
    assert fit["L0"] == pytest.approx(2.5, rel=1e-12)
    assert fit["A"] == pytest.approx(50.0, rel=1e-12)
    assert fit["L_max"] == 18  # counts ≥ 3 up to L = 2.5 ln(5000/3) = 18.5
    assert fit["r2"] == pytest.approx(1.0)


def test_exponential_fit_error_covers_poisson_noise():
    # 200 independent noisy histograms: the stated 1σ error covers the true L0 about 68 % of the
    # time; accept 55–85 % (binomial σ for 200 draws is 3.3 %, so this band is ±4σ).
    rng = np.random.default_rng(1)
    L = np.arange(2, 30)
    hits = 0
    for _ in range(200):
        counts = rng.poisson(2000.0 * np.exp(-L / 3.0))
        fit = exponential_fit(L, counts, n_frames=50)
        hits += abs(fit["L0"] - 3.0) <= fit["L0_err"]
    assert 0.55 <= hits / 200 <= 0.85


def test_exponential_fit_without_decay_or_points():
    fit = exponential_fit(np.arange(2, 6), np.array([5, 6, 7, 8]), 10)
    assert not fit["decays"] and math.isnan(fit["L0"])
    fit = exponential_fit(np.arange(2, 4), np.array([1, 1]), 10)
    assert fit["points"] == 0 and math.isnan(fit["L0"])


def test_spearman_and_block_sem():
    assert spearman(np.arange(10), np.arange(10) ** 3) == pytest.approx(1.0)
    assert spearman(np.arange(10), -np.arange(10)) == pytest.approx(-1.0)
    assert spearman(np.array([1, 2, 2, 3]), np.array([1, 2, 2, 3])) == pytest.approx(1.0)
    assert math.isnan(spearman(np.arange(5), np.ones(5)))
    # White noise: block SEM ≈ σ/√n. With 10 blocks its own relative error is ~1/√(2·9) ≈ 24 %,
    # so a ±60 % band is a 2.5σ check that it is the right order, not a precise estimate.
    x = np.random.default_rng(2).normal(0, 3.0, 10000)
    assert block_sem(x) == pytest.approx(3.0 / 100.0, rel=0.6)


# ---------------------------------------------------------------------------------------------
# Maps and neighbour search
# ---------------------------------------------------------------------------------------------


def test_close_pairs_matches_brute_force():
    rng = np.random.default_rng(3)
    pos = rng.uniform(0, 3, (300, 2))
    rad = rng.uniform(0.05, 0.11, 300)
    i, j = close_pairs(pos, rad)
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    bi, bj = np.nonzero(np.triu(d < rad[:, None] + rad[None], 1))
    assert np.array_equal(np.stack([i, j]), np.stack([bi, bj]))
    i, j = close_pairs(pos, None, 0.32)
    bi, bj = np.nonzero(np.triu(d < 0.32, 1))
    assert np.array_equal(np.stack([i, j]), np.stack([bi, bj]))


def test_pressure_maps_and_stress_maximum():
    m = PressureMaps(half_width=4.0, bins=40, high=3000.0)
    pos = np.array([[0.05, -3.55], [0.05, -3.55], [2.0, 2.0], [-9.0, 0.0]])
    for _ in range(4):
        m.add(pos, np.array([4000.0, 1000.0, 100.0, 1e6]), np.array([True, False, False, True]))
    iy, ix = 2, 20  # y = -3.55 is in the third row from the bottom, x = 0.05 in column 20
    assert m.mean_pressure_chain[iy, ix] == 4000.0
    assert m.mean_pressure_nonchain[iy, ix] == 1000.0
    assert m.high_count_chain[iy, ix] == 1.0 and m.high_count_nonchain.sum() == 0.0
    assert m.high_density_chain[iy, ix] == pytest.approx(1.0 / 0.04)
    assert np.isnan(m.mean_pressure_chain[30, 30])  # never visited
    sm = m.stress_maximum()
    # Cell centre (0.1, -3.5): angle atan2(0.1, 3.5) = 1.64°, wall distance 4 - 3.5014 = 0.499 cm.
    assert sm.angle_deg == pytest.approx(math.degrees(math.atan2(0.1, 3.5)))
    assert sm.distance_from_wall == pytest.approx(4.0 - math.hypot(0.1, 3.5))
    empty = stress_maximum(np.zeros((4, 4)), np.arange(4.0), 2.0)
    assert math.isnan(empty.angle_deg)


# ---------------------------------------------------------------------------------------------
# RunStatistics on synthetic files
# ---------------------------------------------------------------------------------------------


def test_mill_observables_have_their_known_values(tmp_path):
    # A rigid charge of 6 grains whose centre of mass sits at (1, -2) cm, moving at (3, 4) cm/s
    # and spinning at 2 rad/s; the recorded wall torque is exactly M g x_cm.
    radius = np.full(6, 0.1)
    mass = np.array([1.0, 2.0, 1.0, 2.0, 1.0, 3.0])
    offsets = np.array([[-0.3, 0.0], [0.0, 0.3], [0.3, 0.0], [0.0, -0.3], [0.2, 0.2],
                        [-0.1, -0.1]])
    offsets -= (mass[:, None] * offsets).sum(0) / mass.sum()
    pos = offsets + np.array([1.0, -2.0])
    p = np.array([500.0, 1500.0, 2500.0, 3500.0, 0.0, 1200.0])
    M = mass.sum()
    tau = M * G * 1.0
    frames = [{"position": pos, "pressure": p, "velocity": np.tile([3.0, 4.0], (6, 1)),
               "omega": np.full(6, 2.0), "wall_torque": tau, "wall_work": 2.0 * tau * k * 0.01,
               "kinetic_energy": 1.0} for k in range(30)]
    path = write_run(tmp_path / "rigid.h5", frames, radius, mass)
    s = RunStatistics().compute(path).summary()
    assert s["frames"] == 30 and s["truncated"] is False
    assert s["pressure_mean"] == pytest.approx(p.mean())
    assert s["pressure_fraction_above"]["1000"] == pytest.approx(4 / 6)
    assert s["pressure_fraction_above"]["3000"] == pytest.approx(1 / 6)
    assert s["com_angle_deg"] == pytest.approx(math.degrees(math.atan2(1.0, 2.0)))
    ke = 0.5 * M * 25.0 + 0.5 * (0.5 * mass * 0.01 * 4.0).sum()
    assert s["kinetic_energy_mean"] == pytest.approx(ke)
    assert s["kinetic_energy_recorded_mean"] == 1.0
    assert s["wall_torque_mean"] == pytest.approx(tau)
    assert s["torque_balance"]["relative_difference"] == pytest.approx(0.0, abs=1e-12)
    assert s["power_draw"] == pytest.approx(2.0 * tau)
    assert s["power_from_wall_work"] == pytest.approx(2.0 * tau)
    assert s["chains_per_frame"] == 0.0  # no contacts: no chains
    json.dumps(s, allow_nan=False)  # strict JSON


def test_chain_statistics_of_rows(tmp_path):
    # Even frames: one chain of 5; odd frames: the middle grain is weak and the row splits in two
    # chains of 2. Chain max pressures and counts above each level follow from the row pressures.
    radius = np.full(5, 0.1)
    frames = [row_frame(5000.0 if k % 2 == 0 else 800.0) for k in range(20)]
    st = RunStatistics().compute(write_run(tmp_path / "rows.h5", frames, radius))
    t = st.length_table
    assert t["L"].tolist() == [2, 3, 4, 5]
    assert t["per_frame"].tolist() == [1.0, 0.0, 0.0, 0.5]
    # Length 2: chains {0,1} (max 2500) and {3,4} (max 3500): mean 3000. Length 5: max 5000.
    assert t["max_pressure_mean"][0] == pytest.approx(3000.0)
    assert t["max_pressure_mean"][3] == pytest.approx(5000.0)
    # Grains above 2000 dyn: {0,1}: 1, {3,4}: 1 → 1.0; the row of 5: 2500, 5000, 3500 → 3.
    assert t["above_2000"][0] == 1.0 and t["above_2000"][3] == 3.0
    assert t["above_3000"][0] == 0.5 and t["above_3000"][3] == 2.0
    s = st.summary()
    assert s["chains_per_frame"] == pytest.approx(1.5)
    assert s["chain_grain_fraction"] == pytest.approx((10 * 5 + 10 * 4) / (20 * 5))
    assert s["chain_length_max"] == 5


def test_pressure_ratio_against_non_chain_neighbours(tmp_path):
    # A strong row of 3 (5000 dyn) flanked by weak grains of 100 dyn within 4 R̄; far grains of
    # 2000 dyn are outside the neighbourhood: P_i / P_i^(av) = 50 for every member.
    strong = np.stack([np.arange(3) * 0.19, np.zeros(3)], axis=1)
    weak = np.concatenate([strong + [0.0, 0.2], strong - [0.0, 0.2]])
    far = np.array([[3.0, 3.0], [-3.0, 3.0]])
    pos = np.concatenate([strong, weak, far]) + [0.0, -2.0]
    p = np.concatenate([np.full(3, 5000.0), np.full(6, 100.0), np.full(2, 2000.0)])
    radius = np.full(11, 0.1)
    frames = [{"position": pos, "pressure": p, "pairs": [[0, 1], [1, 2]], "fn": [2000.0] * 2}]
    st = RunStatistics().compute(write_run(tmp_path / "ratio.h5", frames, radius))
    assert st.pressure_ratio.tolist() == pytest.approx([50.0, 50.0, 50.0])
    assert st.summary()["pressure_ratio"]["median"] == pytest.approx(50.0)


def test_stress_maximum_at_the_bottom_wall(tmp_path):
    radius = np.full(5, 0.1)
    frames = [row_frame(y=-3.65) for _ in range(5)]
    s = RunStatistics().compute(write_run(tmp_path / "bottom.h5", frames, radius)).summary()
    sm = s["stress_maximum"]
    # The high grains (3500 and 5000 dyn) sit at y = -3.65 between x = -0.19 and 0.19: the
    # smoothed peak is within one 0.2 cm cell of the bottom of the drum and of the row.
    assert abs(sm["angle_deg"]) < 5.0
    assert 0.2 < sm["distance_from_wall"] < 0.55
    assert sm["events"] == 10
    assert sm["events_median_wall_distance"] == pytest.approx(4.0 - 3.65, abs=0.01)


def test_truncated_run_uses_the_frames_it_has(tmp_path):
    radius = np.full(5, 0.1)
    path = write_run(tmp_path / "cut.h5", [row_frame() for _ in range(7)], radius,
                     status="interrupted")
    st = RunStatistics().compute(path)
    s = st.summary()
    assert s["truncated"] is True and s["frames"] == 7
    assert any("truncated" in note for note in s["notes"])


def test_frame_selection(tmp_path):
    radius = np.full(5, 0.1)
    frames = [row_frame(5000.0 if k < 5 else 800.0) for k in range(10)]
    path = write_run(tmp_path / "sel.h5", frames, radius)
    assert RunStatistics(start=5).compute(path).summary()["chains_per_frame"] == 2.0
    assert RunStatistics(stride=5).compute(path).summary()["frames"] == 2
    with pytest.raises(RunFileError, match="empty"):
        RunStatistics(start=50).compute(path)


def test_csv_export(tmp_path):
    radius = np.full(5, 0.1)
    st = RunStatistics().compute(write_run(tmp_path / "c.h5", [row_frame()] * 3, radius))
    paths = st.write_csv(tmp_path / "csv")
    assert [p.name for p in paths] == ["per_frame.csv", "chain_lengths.csv", "chains.csv",
                                       "pressure_ratio.csv", "maps.csv"]
    header = (tmp_path / "csv" / "chain_lengths.csv").read_text().splitlines()[0]
    assert header.startswith("L,chains,per_frame,max_pressure_mean_dyn")
    assert len((tmp_path / "csv" / "chains.csv").read_text().splitlines()) == 4
    with pytest.raises(OutputError, match="--overwrite"):
        st.write_csv(tmp_path / "csv")
    st.write_csv(tmp_path / "csv", overwrite=True)


def test_files_that_cannot_be_analysed(tmp_path):
    radius = np.full(5, 0.1)
    no_contacts = write_run(tmp_path / "nc.h5", [row_frame()], radius, contacts=False)
    with pytest.raises(RunFileError, match="contacts"):
        RunStatistics().compute(no_contacts)
    empty = write_run(tmp_path / "empty.h5", [], radius)
    with pytest.raises(RunFileError, match="no committed frames"):
        RunStatistics().compute(empty)
    text = tmp_path / "notes.h5"
    text.write_text("hello")
    with pytest.raises(RunFileError, match="not an HDF5"):
        open_run(text)
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = 1
    with pytest.raises(RunFileError, match="not a tmill run"):
        open_run(foreign)
    broken = write_run(tmp_path / "broken.h5", [row_frame()], radius)
    with h5py.File(broken, "a") as f:
        del f["frames/step"]
    with pytest.raises(RunFileError) as err:
        RunStatistics().compute(broken)
    assert "\n" not in str(err.value) and "broken.h5" in str(err.value)


@pytest.mark.cli
def test_analysis_works_without_taichi(tmp_path):
    # Block the taichi import in a fresh interpreter: the whole analysis package, figures included,
    # must import and run on a machine without Taichi.
    import subprocess
    import sys

    path = write_run(tmp_path / "nt.h5", [row_frame()] * 3, np.full(5, 0.1))
    code = (
        "import sys; sys.modules['taichi'] = None\n"
        "import tmill.analysis, tmill.analysis.figures, tmill.reproduce.paper\n"
        "from tmill.analysis.statistics import RunStatistics\n"
        "from tmill.analysis.figures import figure2\n"
        f"st = RunStatistics().compute({str(path)!r})\n"
        "figure2([st])\n"
        "assert 'taichi' not in [m for m in sys.modules if sys.modules[m] is not None]\n"
        "print(st.summary()['chains_per_frame'])\n"
    )
    import os

    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root), "MPLBACKEND": "Agg"}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root,
                         env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "1.0"
