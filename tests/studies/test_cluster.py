"""``tmill sweep --cluster slurm|pbs``: the job script dask-jobqueue would submit, and the
option errors. No batch system is needed: the cluster is made (its scheduler runs here) but
never scaled, so no job is submitted."""

from __future__ import annotations

import os
import sys

import pytest

from tmill.cli import main

STUDY = """
[set]
"run.measure_time" = 0.01
[grid]
"mill.omega" = [5.0]
"""


@pytest.fixture
def study(tmp_path):
    from helpers import SCENES

    p = tmp_path / "c.toml"
    base = os.path.relpath(SCENES / "tests" / "small-mill.toml", tmp_path)
    p.write_text(f'base = "{base}"\n{STUDY}')
    return p


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize("kind, expected", [
    ("slurm", ["#SBATCH -p short", "#SBATCH --cpus-per-task=4", "#SBATCH --mem=8G",
               "#SBATCH -t 01:30:00"]),
    ("pbs", ["#PBS -q short", "#PBS -l select=1:ncpus=4:mem=", "#PBS -l walltime=01:30:00"]),
])
def test_job_script_carries_the_options(kind, expected):
    pytest.importorskip("dask_jobqueue")
    from tmill.studies.dask_runner import ClusterSpec, job_cluster

    spec = ClusterSpec(kind, queue="short", cores=4, memory="8GB", walltime="01:30:00", jobs=3)
    cluster = job_cluster(spec, name="tmill-test")
    try:
        script = cluster.job_script()
    finally:
        cluster.close()
    for line in expected:
        assert line in script, script
    # One single-threaded worker process per core of the job.
    assert "--nworkers 4" in script and "--nthreads 1" in script, script
    assert spec.job_count(100) == 3
    assert ClusterSpec(kind, cores=4).job_count(10) == 3  # one worker per run to do


@pytest.mark.parametrize("args, needle", [
    (["--queue", "short"], "--queue"),
    (["--cluster", "slurm", "--workers", "2"], "--workers"),
    (["--cluster", "slurm", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
    (["--cluster", "slurm", "--walltime", "4h"], "--walltime"),
    (["--cluster", "pbs", "--memory", "16XB"], "--memory"),
    (["--cluster", "slurm", "--cores", "0"], "--cores"),
    (["--cluster", "slurm", "--jobs", "0"], "--jobs"),
])
def test_bad_cluster_options_are_one_line_errors(study, tmp_path, capsys, args, needle):
    pytest.importorskip("dask_jobqueue")
    assert main(["sweep", str(study), "--out", str(tmp_path / "o"), *args]) == 2
    line = one_line_error(capsys)
    assert line.startswith("tmill sweep: error:") and needle in line, line
    assert not (tmp_path / "o").exists()  # refused before anything was written


def test_missing_dask_jobqueue_is_one_line_with_the_install_hint(study, tmp_path, capsys,
                                                                 monkeypatch):
    monkeypatch.setitem(sys.modules, "dask_jobqueue", None)  # import fails as if not installed
    assert main(["sweep", str(study), "--out", str(tmp_path / "o"), "--cluster", "slurm"]) == 2
    line = one_line_error(capsys)
    assert "dask-jobqueue is not installed" in line and "pip install 'tmill[cluster]'" in line


def test_without_the_submit_command_the_sweep_says_where_to_run(study, tmp_path, capsys,
                                                                 monkeypatch):
    pytest.importorskip("dask_jobqueue")
    pytest.importorskip("distributed")
    import shutil

    monkeypatch.setattr(shutil, "which", lambda cmd, *a, **k: None)  # no sbatch here
    assert main(["-q", "sweep", str(study), "--out", str(tmp_path / "o"), "--cluster", "slurm",
                 "--cores", "2", "--memory", "2GB", "--no-plots"]) == 2
    line = one_line_error(capsys)
    assert "sbatch not found" in line and "login node" in line, line
