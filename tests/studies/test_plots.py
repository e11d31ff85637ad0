"""Study plots from rows alone: the peak of a sampled curve, and the power curves of a study over
a second parameter (one curve per lifter count), drawn with the other plots."""

from __future__ import annotations

import math

import pytest

from tmill.studies.peaks import parabola_peak
from tmill.studies.plots import draw_study_plots, power_peaks

pytest.importorskip("matplotlib")

SPEEDS = [0.2, 0.5, 0.8, 0.9, 1.0, 1.25, 1.5]


def test_parabola_peak_is_exact_for_a_parabola_and_says_when_unbracketed():
    y = [-(x - 0.87) ** 2 for x in SPEEDS]
    pk = parabola_peak(SPEEDS[::-1], y[::-1])  # any order
    assert pk.bracketed and pk.x == pytest.approx(0.87) and pk.y == pytest.approx(0.0)
    assert (pk.x_sample, pk.spacing) == (0.9, pytest.approx(0.1))
    rising = parabola_peak(SPEEDS, SPEEDS)
    assert not rising.bracketed and rising.x == 1.5 and rising.spacing == pytest.approx(0.25)
    one = parabola_peak([0.3, 0.6], [1.0, math.nan])
    assert (one.x, one.bracketed) == (0.3, False) and math.isnan(one.spacing)
    with pytest.raises(ValueError):
        parabola_peak([0.5], [math.nan])


def rows_over_lifters() -> list[dict]:
    """results.csv rows (strings, as read back) of a grid lifter count × Ω with power peaks at
    1.3, 0.9 and 0.85 Ω_c."""
    rows = []
    for count, top in (("0", 1.3), ("8", 0.9), ("16", 0.85)):
        for x in SPEEDS:
            p = 1e6 * (2.0 - (x - top) ** 2)
            rows.append({"id": f"lifters_count{count}_x{x}", "status": "complete",
                         "mill.lifters.count": count, "mill.omega": str(15.66 * x),
                         "omega": str(15.66 * x), "omega_c": "15.66",
                         "omega_over_omega_c": str(x), "froude": str(x * x),
                         "regime": "cascading", "power_draw": str(p),
                         "power_draw_W": str(p * 1e-7), "power_draw_sem": str(0.01 * p)})
    return rows


def test_power_curves_one_per_lifter_count_with_their_peaks(tmp_path):
    rows = rows_over_lifters()
    peaks = power_peaks(rows)
    assert [label for label, _ in peaks] == [f"mill.lifters.count = {n}" for n in (0, 8, 16)]
    assert [pk.x for _, pk in peaks] == [pytest.approx(v) for v in (1.3, 0.9, 0.85)]
    paths = draw_study_plots(rows, tmp_path / "plots", title="lifters")
    assert [p.name for p in paths] == ["power.png", "power_curves.png", "angles.png",
                                       "regimes.png"]
    assert all(p.stat().st_size > 5000 for p in paths)


def test_no_power_curves_without_a_second_parameter(tmp_path):
    rows = [r for r in rows_over_lifters() if r["mill.lifters.count"] == "8"]
    names = [p.name for p in draw_study_plots(rows, tmp_path)]
    assert "power_curves.png" not in names


def test_grinding_plot_only_for_runs_whose_grains_break(tmp_path):
    rows = [r for r in rows_over_lifters() if r["mill.lifters.count"] == "0"]
    assert "grinding.png" not in [p.name for p in draw_study_plots(rows, tmp_path / "a")]
    for k, r in enumerate(rows):
        r.update({"grinding.events": str(10 * (k + 1)), "grinding.rate_top": str(0.01 * k),
                  "grinding.rate_top_err": str(0.002), "grinding.events_per_revolution":
                  str(3.0 + k)})
    paths = draw_study_plots(rows, tmp_path / "b", title="grinding")
    assert paths[-1].name == "grinding.png" and paths[-1].stat().st_size > 5000
