"""The analysis of a run whose grains break (a variable number of grains): every per-frame
quantity is that of the frame's own grains, grains followed across frames by id."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from variable_helpers import IDS, write_variable_run

from helpers import G
from tmill.analysis.chains import ForceChains
from tmill.analysis.charge import charge_shape
from tmill.analysis.comminution import Comminution
from tmill.analysis.statistics import RunStatistics
from tmill.analysis.wear import LinerWear
from tmill.cli import main
from tmill.fracture import WeibullStress
from tmill.io import RunFile
from tmill.studies import regimes


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return write_variable_run(tmp_path_factory.mktemp("var") / "v.h5", with_species=True,
                              with_collisions=True)


@pytest.fixture(scope="module")
def stats(run):
    extra = [Comminution(), LinerWear()]
    return RunStatistics(by_species=True, extra=extra).compute(run.path), extra


def frames_of(run):
    with RunFile(run.path) as rf:
        return [rf.frame(k) for k in range(rf.n_frames)]


def test_per_frame_quantities_are_those_of_the_frames(run, stats):
    st, _ = stats
    frames = frames_of(run)
    fc = ForceChains()
    np.testing.assert_array_equal(st.grains_series, [len(x) for x in IDS])
    for t, f in enumerate(frames):
        assert st.pressure_mean_series[t] == pytest.approx(f.pressure.mean(), rel=1e-14)
        fc.compute_frame(f)
        assert st.chains_per_frame_series[t] == fc.n_chains
        assert st.chain_grains_series[t] == int((fc.labels >= 0).sum())
        com = (f.mass[:, None] * f.position).sum(0) / f.mass.sum()
        np.testing.assert_allclose(st.com[t], com, rtol=1e-13)
        ke = (0.5 * (f.mass * (f.velocity ** 2).sum(1)).sum()
              + 0.5 * (f.inertia * f.omega ** 2).sum())
        assert st.kinetic_energy_series[t] == pytest.approx(ke, rel=1e-13)
    grav = np.mean([f.mass.sum() * G * st.com[t, 0] for t, f in enumerate(frames)])
    assert st.torque_balance["gravity_torque_mean"] == pytest.approx(grav, rel=1e-13)
    assert st.n_frames == 5


def test_summary_reports_the_changing_grains(run, stats):
    st, _ = stats
    frames = frames_of(run)
    s = st.summary()
    assert s["grains"] == 6 and s["total_mass"] == pytest.approx(frames[0].mass.sum())
    v = s["variable_grains"]
    assert (v["grains_first_frame"], v["grains_last_frame"], v["ids_issued"]) == (6, 12, 18)
    assert v["breakage_events"] == 6 and v["fines_pieces"] == 2 and v["pieces"] == 12
    assert v["fines_mass"] == pytest.approx(frames[-1].fines_mass)
    assert any("grains break" in n for n in s["notes"])
    want = np.mean(st.chain_grains_series / st.grains_series)
    assert s["chain_grain_fraction"] == pytest.approx(want)
    per_frame = st.tables()["per_frame.csv"]
    np.testing.assert_array_equal(per_frame["grains"], [len(x) for x in IDS])
    np.testing.assert_allclose(per_frame["fines_mass_g"], [f.fines_mass for f in frames])
    # The species split looks each frame's grains up by id (pieces take their parent's).
    with RunFile(run.path) as rf:
        sid = rf.species_id
    frames_ore = sum(int((sid[f.ids] == 1).sum()) for f in frames)
    assert s["species"]["ore"]["grain_frames"] == frames_ore
    assert s["species"]["ore"]["grains"] == int((sid == 1).sum())


def test_the_charge_is_that_of_the_frames(run, stats):
    st, _ = stats
    direct = charge_shape(run.path)
    for name in ("toe_deg", "shoulder_deg", "airborne_fraction", "bed_area"):
        np.testing.assert_array_equal(st.charge.series(name), direct.series(name), err_msg=name)


def test_comminution_follows_the_grains_by_id(run, stats):
    _, (comm, wear) = stats
    frames = frames_of(run)
    r = comm.result
    model = WeibullStress()
    for t, f in enumerate(frames):
        h = model.hazard(f.pressure, f.radius).sum()
        assert r.stress.frame_total[t] == pytest.approx(h, rel=1e-12)
    assert r.stress.per_grain.shape == (18,)
    assert r.has_collisions and r.impact.events > 0
    assert wear.result is not None and wear.result.impacts.sum() > 0


def test_analyze_summary_of_a_variable_run(run, tmp_path, capsys):
    out = tmp_path / "s.json"
    assert main(["analyze", str(run.path), "--summary", str(out), "--csv",
                 str(tmp_path / "csv"), "--by-species"]) == 0
    text = capsys.readouterr().out
    assert "grains break" in text and "6 grains" in text
    s = json.loads(out.read_text())
    assert s["variable_grains"]["ids_issued"] == 18 and s["frames"] == 5
    with open(tmp_path / "csv" / "per_frame.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["grains"]) for r in rows] == [len(x) for x in IDS]


def test_regime_metrics_use_each_frames_grains(run):
    frames = frames_of(run)
    m = regimes.measure(run.path)
    assert m["frames_used"] == 5
    com = np.mean([(f.mass[:, None] * f.position).sum(0) / f.mass.sum() for f in frames], axis=0)
    assert m["com_radius_fraction"] == pytest.approx(np.hypot(*com) / 4.0, rel=1e-13)
    assert 0.0 <= m["airborne_fraction"] <= 1.0
