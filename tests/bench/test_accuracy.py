"""``tmill accuracy``: the quick study end to end, its results.json round trip, the state
carrying it relies on, and the independent RK4 reference against the exact limits."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from helpers import assert_one_line_error
from tmill.validation import exact
from tmill.validation.reference import reference_impacts


@pytest.mark.slow  # the quick study end to end: a long validation (-m slow)
def test_quick_study_writes_report_results_and_plots(run_cli, tmp_path):
    out = tmp_path / "acc"
    r = run_cli("accuracy", "--quick", "--out", out, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    md = (out / "accuracy.md").read_text()
    assert "tmill accuracy --quick --out" in md  # the exact command is in the report
    assert "## Headline" in md and "## Recommendation" in md
    for label in ("Gear5 c₀=3/16", "Gear5 c₀=3/20", "Verlet"):
        assert label in md
    res = json.loads((out / "results.json").read_text())
    assert set(res) >= {"meta", "plan", "cost", "impacts", "reference", "incline", "drift",
                        "drum", "history", "history_reference"}
    assert "## The history laws" in md and set(res["history"]) == {"hooke_history",
                                                                   "hertz_history"}
    assert len(res["drum"]["runs"]) == 3  # two seeds at the default dt, one reference
    for run in res["drum"]["runs"]:
        assert abs(run["ledger"]["relative_residual"]) < 0.05
    for png in ("cost.png", "headon.png", "oblique.png", "incline_drift.png", "drum.png",
                "history.png"):
        assert (out / png).stat().st_size > 10_000
        assert f"]({png})" in md
    # The report can be rebuilt from the JSON alone.
    (out / "accuracy.md").unlink()
    r = run_cli("accuracy", "--replot", "--out", out)
    assert r.returncode == 0, r.stderr
    assert (out / "accuracy.md").read_text() == md


def test_replot_without_results_is_a_one_line_error(run_cli, tmp_path):
    assert_one_line_error(run_cli("accuracy", "--replot", "--out", tmp_path), "results.json",
                          "tmill accuracy --out")
    assert_one_line_error(run_cli("accuracy", "--out", tmp_path / "no" / "such"),
                          "does not exist")
    assert_one_line_error(run_cli("accuracy", "--only", "history", "--out", tmp_path),
                          "results.json", "tmill accuracy --out")
    (tmp_path / "results.json").write_text('{"meta": {}}')
    for mode in (["--replot"], ["--only", "history"]):
        assert_one_line_error(run_cli("accuracy", *mode, "--out", tmp_path), "results.json",
                              "not the results")


def test_results_json_round_trips_through_the_typed_results():
    """The committed full study: read into typed records and written back, byte for byte."""
    from tmill.bench.accuracy.results import Results, clean

    text = (Path(__file__).resolve().parents[2] / "docs" / "accuracy" / "results.json").read_text()
    res = Results.from_json(json.loads(text))
    assert res.drum.runs[0].ledger.revolutions
    assert json.dumps(clean(res.to_json()), indent=1) == text


def test_oblique_regime_table_reads_the_committed_study():
    """The report's ε_t table by regime, built from the committed full study: each cell is the
    worst |engine − reference| of its regime, and the sliding limit converges at second order
    (the friction correction at crossings) while the regime between the limits does not."""
    from tmill.bench.accuracy.plan import DEFAULT
    from tmill.bench.accuracy.report import Context, drum_comparison, recommend
    from tmill.bench.accuracy.results import Results
    from tmill.bench.accuracy.sections import _oblique_by_regime

    text = (Path(__file__).resolve().parents[2] / "docs" / "accuracy" / "results.json").read_text()
    res = Results.from_json(json.loads(text))
    dts = sorted(res.plan.dts, reverse=True)
    rows = {}
    for line in _oblique_by_regime(Context(res, res.meta.tc, dts, drum_comparison(res),
                                           recommend(res))):
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == len(dts) + 3 and cells[0] == "Gear5 c₀=3/20":
            rows[cells[1]] = cells[2:]
    assert len(rows) == 5
    ratios = [it.g_t / it.g_n for it in res.plan.oblique]
    k5 = dts.index(5e-6)
    ref = res.reference["unclamped"].restitution_t
    et = res.impact_at("unclamped", DEFAULT.key, 5e-6).et
    worst = max(abs(et[k] - ref[k]) for k, q in enumerate(ratios) if q == max(ratios))
    sliding = rows["sliding (g_t/g_n = 50), unclamped"]
    assert float(sliding[k5]) == pytest.approx(worst, rel=0.06)  # printed to two digits
    # Second order: the least-squares slope, printed to one decimal.
    assert float(sliding[-1]) >= 1.8 and float(rows["sliding (g_t/g_n = 50), clamped"][-1]) >= 1.8
    assert float(rows["between (0.01 < g_t/g_n < 50)"][-1]) < 1.5


def test_carry_state_rescales_the_nordsieck_values_across_schemes_and_dt():
    from tmill.bench.accuracy import carry_state
    from tmill.engine.simulation import Simulation
    from tmill.scene import load_scene

    def sc(scheme: str, dt: float):
        return load_scene({"grains": {"positions": [[0, 0.3], [0.25, 0.3]], "radii": [0.1, 0.1],
                                      "velocities": [[2.0, 0.0], [-1.0, 0.5]]},
                           "mill": {"diameter": 2.0, "omega": 3.0},
                           "integrator": {"scheme": scheme, "dt": dt},
                           "run": {"settle_time": 0, "spinup_time": 0, "measure_time": 0,
                                   "frame_interval": dt}})

    a = Simulation(sc("gear5", 4e-6))
    a.run(steps=500)
    xa, va = a.kinematics()
    q = a.checkpoint()["q"]
    b = Simulation(sc("verlet", 1e-6))
    carry_state(b, q, 4e-6)
    xb, vb = b.kinematics()
    assert b.step == 0 and b.wall_work == 0.0
    np.testing.assert_array_equal(xb, xa)
    np.testing.assert_allclose(vb, va, rtol=1e-14)
    # Continuing both for the same time stays close (they integrate the same free flight).
    a.run(steps=100)
    b.run(steps=400)
    np.testing.assert_allclose(b.kinematics()[0], a.kinematics()[0], atol=1e-9)
    a.close()
    b.close()


def test_reference_integration_reproduces_the_exact_results():
    r08 = 0.08
    m = 2.5 * math.pi * r08**2
    pair, wall = exact.HeadOn(8e6, 800.0, 0.5 * m, 1.0), exact.HeadOn(8e6, 800.0, m, 1.0)
    # Head-on: e_n and t_c, unclamped and clamped.
    for clamp in (False, True):
        ref = reference_impacts(np.array([False, True]), r08, r08, 1.0, 0.0, clamp=clamp,
                                steps_per_contact=1000)
        for k, h in enumerate((pair, wall)):
            assert ref.restitution_n[k] == pytest.approx(h.restitution(clamp), rel=1e-9)
            assert ref.contact_time[k] == pytest.approx(h.contact_time(clamp), rel=1e-9)
            assert ref.max_overlap[k] == pytest.approx(h.max_overlap, rel=1e-5)
    # Never sliding (μ huge): ε_t = exp(−3 γ_T t_c) exactly, for a wall at any speed.
    ref = reference_impacts(np.array([True]), r08, 0.0, 5.0, 0.05, mu=1e6,
                            steps_per_contact=1000)
    want = exact.sticking_tangential_restitution(3000.0, wall.contact_time())
    assert ref.restitution_t[0] == pytest.approx(want, rel=1e-9)
    # Sliding throughout on a wall, clamped F_N: ε_t = 1 − 3μ(1 + e_n) g_n/g_t and
    # |Δω| = 2μ(1 + e_n) g_n/R.
    ref = reference_impacts(np.array([True]), r08, 0.0, 1.0, 50.0, clamp=True,
                            steps_per_contact=1000)
    e_n = wall.restitution(True)
    assert ref.restitution_t[0] == pytest.approx(
        exact.sliding_tangential_restitution(0.5, e_n, 1.0, 50.0), rel=1e-9)
    assert abs(ref.spin_change[0]) == pytest.approx(
        exact.sliding_spin_change_wall(0.5, e_n, 1.0, r08), rel=1e-9)
    # An earlier independent RK4 integration for two R = 0.08 discs, unclamped:
    # g_t/g_n = 0.01 at g_n = 0.01 cm/s, and g_t/g_n = 50 at g_n = 0.3 and 0.01 cm/s.
    ref = reference_impacts(np.array([False] * 3), r08, r08, np.array([0.01, 0.3, 0.01]),
                            np.array([0.0001, 15.0, 0.5]), steps_per_contact=1000)
    np.testing.assert_allclose(ref.restitution_t, [0.2050, 0.962, 0.943], atol=6e-4)
