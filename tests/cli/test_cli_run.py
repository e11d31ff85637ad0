"""``tmill run`` and ``tmill bench`` from the command line: outputs, refusals, one-line errors."""

from __future__ import annotations

import pytest

from helpers import SCENES, assert_one_line_error
from tmill.io import RunFile

SMALL = SCENES / "tests" / "small-mill.toml"


def test_run_writes_a_complete_file_and_refuses_to_overwrite(run_cli, tmp_path):
    out = tmp_path / "small.h5"
    r = run_cli("run", SMALL, "--out", out, "--set", "run.measure_time=0.01", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "µs/step" in r.stdout and "particle-steps/s" in r.stdout
    with RunFile(out) as rf:
        assert rf.status == "complete" and rf.n_frames == 2
    before = out.read_bytes()
    r = run_cli("run", SMALL, "--out", out)
    assert_one_line_error(r, str(out), "--overwrite")
    assert out.read_bytes() == before  # nothing the user had is lost
    r = run_cli("run", SMALL, "--out", out, "--set", "run.measure_time=0.005", "--overwrite",
                "--quiet")
    assert r.returncode == 0, r.stderr
    with RunFile(out) as rf:
        assert rf.n_frames == 1


@pytest.mark.parametrize("args, needles", [
    (["--set", "mill.omgea=3"], ["mill.omgea", "did you mean 'omega'"]),
    (["--set", "grains.count=-3"], ["grains.count", "≥ 1"]),
    (["--set", "grains.count=100000"], ["grains.count", "cannot insert"]),
    (["--set", "integrator.dt=1e-4"], ["integrator.dt", "stability bound", "use dt ="]),
    (["--set", "contact.mu=nan"], ["contact.mu", "finite"]),
    (["--set", "integrator.scheme='rk4'"], ["integrator.scheme", "gear5"]),
    (["--set", "novalue"], ["key=value"]),
])
def test_bad_overrides_get_one_line_errors(run_cli, tmp_path, args, needles):
    r = run_cli("run", SMALL, "--out", tmp_path / "x.h5", *args)
    assert_one_line_error(r, *needles)
    assert not (tmp_path / "x.h5").exists()


def test_bad_scene_files_get_one_line_errors(run_cli, tmp_path):
    (tmp_path / "typo.toml").write_text("[grains]\ncount = 10\nradius = [0.1, 0.1]\n[mil]\n")
    assert_one_line_error(run_cli("run", "typo.toml"), "typo.toml", "mil")
    (tmp_path / "broken.toml").write_text("[grains\n")
    assert_one_line_error(run_cli("run", "broken.toml"), "broken.toml", "invalid TOML")
    (tmp_path / "overlap.toml").write_text(
        "[grains]\npositions = [[0, 0], [0.1, 0]]\nradii = [0.1, 0.1]\n[mill]\n")
    assert_one_line_error(run_cli("run", "overlap.toml"), "grains.positions[1]", "overlaps")
    (tmp_path / "outside.toml").write_text(
        "[grains]\npositions = [[0, 0], [3.95, 0]]\nradii = [0.1, 0.1]\n[mill]\n")
    assert_one_line_error(run_cli("run", "outside.toml"), "grains.positions[1]", "outside")
    assert_one_line_error(run_cli("run", "missing.toml"), "missing.toml", "no such")


def test_bad_arguments_and_unwritable_outputs(run_cli, tmp_path):
    assert_one_line_error(run_cli("run"), "scene file")
    assert_one_line_error(run_cli("run", SMALL, "--arch", "tpu"), "--arch")
    (tmp_path / "afile").write_text("not a directory")
    assert_one_line_error(run_cli("run", SMALL, "--out", tmp_path / "afile" / "x.h5"),
                          "cannot create directory")
    assert_one_line_error(run_cli("bench", "--sizes", "abc"), "--sizes")
    assert_one_line_error(run_cli("frobnicate"), "invalid choice")


def test_resume_of_a_complete_run_is_refused(run_cli, tmp_path):
    out = tmp_path / "done.h5"
    assert run_cli("run", SMALL, "--out", out, "--set", "run.measure_time=0.005",
                   "--quiet").returncode == 0
    assert_one_line_error(run_cli("run", "--resume", out), "already complete")


def test_startup_is_measured_in_fresh_processes(tmp_path):
    """The start-up benchmark's stages come from new processes (cold: an empty Taichi cache;
    warm: the cache the cold run filled); no time is asserted, only what is reported."""
    from tmill.bench.startup import format_startup, measure_startup

    res = measure_startup(SCENES / "tests" / "two-discs.toml", repeats=1)
    assert [r.kind for r in res] == ["warm", "cold"]
    for r in res:
        stages = r.import_s + r.simulation_s + r.first_frame_s
        assert 0 < stages < r.total_s  # the process also starts and exits the interpreter
    assert "warm" in format_startup(res) and "cold" in format_startup(res)


def test_bench_refuses_sizing_keys_and_bad_keys_in_one_line(run_cli):
    """``tmill bench --set`` takes scene keys, not the ones the bench sizes itself, and a bad key
    is refused before any drum is prepared."""
    assert_one_line_error(run_cli("bench", "--set", "grains.count=5"), "grains.count", "--sizes")
    assert_one_line_error(run_cli("bench", "--froude", "--set", "mill.omega=3"), "mill.omega")
    assert_one_line_error(run_cli("bench", "--set", "engine.skinn=0.04"), "skinn")
