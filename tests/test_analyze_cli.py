"""``tmill analyze`` and ``tmill figures`` on synthetic run files, including truncated and foreign
files (exit 2 with one line on stderr)."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
from test_statistics import row_frame, write_run

from tmill.cli import main

RADIUS = np.full(5, 0.1)


@pytest.fixture
def run(tmp_path):
    frames = [row_frame(5000.0 if k % 2 == 0 else 800.0) for k in range(12)]
    for k, fr in enumerate(frames):
        fr["wall_torque"] = 100.0 + k
    return write_run(tmp_path / "rows.h5", frames, RADIUS)


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_analyze_prints_and_writes_json_and_csv(run, tmp_path, capsys):
    summary = tmp_path / "s.json"
    rc = main(["analyze", str(run), "--summary", str(summary), "--csv", str(tmp_path / "csv")])
    out = capsys.readouterr().out
    assert rc == 0
    assert "chains" in out and "L0" in out and "power draw" in out
    s = json.loads(summary.read_text())
    for key in ("frames", "pressure_mean", "pressure_fraction_above", "com_angle_deg",
                "kinetic_energy_mean", "chains_per_frame", "chain_length_decay",
                "wall_torque_mean", "power_draw", "torque_balance", "truncated"):
        assert key in s, key
    assert s["frames"] == 12
    assert s["chains_per_frame"] == pytest.approx(1.5)
    assert set(s["pressure_fraction_above"]) >= {"1000", "3000"}
    assert s["wall_torque_mean"] == pytest.approx(105.5)
    assert s["power_draw"] == pytest.approx(2.0 * 105.5)  # Ω = 2 rad/s in the synthetic scene
    assert {p.name for p in (tmp_path / "csv").iterdir()} == {
        "per_frame.csv", "chain_lengths.csv", "chains.csv", "pressure_ratio.csv", "maps.csv"}


def test_analyze_refuses_to_overwrite(run, tmp_path, capsys):
    summary = tmp_path / "s.json"
    summary.write_text("{}")
    assert main(["analyze", str(run), "--summary", str(summary)]) == 2
    assert "--overwrite" in one_line_error(capsys)
    assert summary.read_text() == "{}"
    assert main(["analyze", str(run), "--summary", str(summary), "--overwrite", "--quiet"]) == 0
    assert json.loads(summary.read_text())["frames"] == 12
    (tmp_path / "csv").mkdir()
    (tmp_path / "csv" / "maps.csv").write_text("x")
    assert main(["analyze", str(run), "--csv", str(tmp_path / "csv")]) == 2
    assert "maps.csv" in one_line_error(capsys)


def test_analyze_options_change_the_rule(run, tmp_path, capsys):
    summary = tmp_path / "s.json"
    assert main(["analyze", str(run), "--summary", str(summary), "--quiet",
                 "--threshold", "2000", "--criterion", "printed", "--stride", "2"]) == 0
    s = json.loads(summary.read_text())
    assert s["chain_rule"] == {"threshold": 2000.0, "alignment": 0.85, "criterion": "printed"}
    assert s["frames"] == 6


def test_analyze_truncated_file_says_so(tmp_path, capsys):
    path = write_run(tmp_path / "cut.h5", [row_frame() for _ in range(4)], RADIUS,
                     status="running")
    assert main(["analyze", str(path)]) == 0
    cap = capsys.readouterr()
    assert cap.err.count("\n") == 1 and "truncated" in cap.err and "4 committed" in cap.err
    assert "truncated run" in cap.out


@pytest.mark.parametrize("kind", ["foreign", "text", "missing", "no-contacts", "damaged"])
def test_unusable_files_exit_2_with_one_line(kind, tmp_path, capsys):
    path = tmp_path / f"{kind}.h5"
    if kind == "foreign":
        with h5py.File(path, "w") as f:
            f["data"] = np.arange(3)
    elif kind == "text":
        path.write_text("not hdf5")
    elif kind == "no-contacts":
        write_run(path, [row_frame()], RADIUS, contacts=False)
    elif kind == "damaged":
        write_run(path, [row_frame()], RADIUS)
        with h5py.File(path, "a") as f:
            del f["particles/grains/pressure"]
    for command in (["analyze", str(path)], ["figures", str(path), "--out", str(tmp_path / "f")]):
        assert main(command) == 2
        err = one_line_error(capsys)
        assert str(path) in err


def test_figures_for_one_run_png_and_pdf(run, tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["figures", str(run), "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    for stem in ("fig1", "fig2", "fig3", "fig4", "pressure_ratio"):
        assert {f"{stem}.png", f"{stem}.pdf"} <= names
    assert (out / "fig2.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "fig2.pdf").read_bytes()[:4] == b"%PDF"
    capsys.readouterr()
    assert main(["figures", str(run), "--out", str(out)]) == 2
    assert "--overwrite" in one_line_error(capsys)


def test_figures_three_regimes_side_by_side(tmp_path, capsys):
    runs = []
    for k, omega in enumerate((2.0, 10.0, 19.0)):
        frames = [row_frame(5000.0 - 1000.0 * k) for _ in range(3)]
        runs.append(str(write_run(tmp_path / f"r{k}.h5", frames, RADIUS, omega=omega)))
    out = tmp_path / "figs"
    assert main(["figures", *runs, "--out", str(out), "--formats", "png",
                 "--no-snapshots"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["fig2.png", "fig3.png", "fig4.png", "fig5.png", "fig6.png",
                     "pressure_ratio.png"]
    assert "wrote 6 files" in capsys.readouterr().out


def test_figures_rejects_bad_formats(run, tmp_path, capsys):
    assert main(["figures", str(run), "--out", str(tmp_path / "f"), "--formats", "gif"]) == 2
    assert "--formats" in one_line_error(capsys)


def test_shared_colour_scales_and_axis_units(tmp_path):
    from tmill.analysis.figures import figure2, figure_maps, map_scales
    from tmill.analysis.statistics import RunStatistics

    stats = []
    for k in range(3):
        frames = [row_frame(5000.0 + 3000.0 * k) for _ in range(3)]
        stats.append(RunStatistics().compute(write_run(tmp_path / f"s{k}.h5", frames, RADIUS)))
    pmax, dmax = map_scales(stats)
    figs = [figure_maps(st, pmax, dmax) for st in stats]
    clims = {tuple(im.get_clim()) for fig in figs for ax in fig.axes for im in ax.get_images()}
    assert clims == {(0.0, pmax), (0.0, dmax)}
    for fig in [*figs, figure2(stats)]:
        for ax in fig.axes:
            if ax.get_label() != "<colorbar>":
                assert "(" in ax.get_xlabel() and "(" in ax.get_ylabel(), ax.get_xlabel()
