"""Exports of a run whose grains break: the XDMF sidecar with a grid of each frame's own size,
GSD frames with their own N and ids, and the LAMMPS deck refused in one line."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from test_xdmf import check_references
from variable_helpers import IDS, write_variable_run

from tmill.analysis import ForceChains
from tmill.cli import main
from tmill.commands.xdmf import chain_labels
from tmill.io import RunFile
from tmill.io.xdmf import chains_path, grains_path, write_xdmf


@pytest.fixture
def run(tmp_path):
    return write_variable_run(tmp_path / "v.h5")


def test_xdmf_gives_each_frame_a_grid_of_its_own_size(run):
    out = write_xdmf(run.path, chains=chain_labels(run.path))
    grids = check_references(out)
    assert len(grids) == 5
    with h5py.File(grains_path(run.path), "r") as g, h5py.File(chains_path(run.path)) as c:
        radius, labels = g["radius"][...], c["chain_label"][...]
    assert labels.shape == (5, 12)
    fc = ForceChains()
    with RunFile(run.path) as rf:
        for k, grid in enumerate(grids):
            fr = rf.frame(k)
            assert grid.find("Topology").get("NumberOfElements") == str(fr.n)
            slab = grid.find("Geometry/DataItem")
            assert slab.get("Dimensions") == f"{fr.n} 2"
            names = {a.get("Name") for a in grid.findall("Attribute")}
            assert names == {"radius", "pressure", "omega", "id", "chain"}
            for a in grid.findall("Attribute"):
                assert a.find("DataItem").get("Dimensions") == str(fr.n)
            np.testing.assert_array_equal(radius[k, : fr.n], fr.radius)
            assert np.isnan(radius[k, fr.n:]).all()
            np.testing.assert_array_equal(labels[k, : fr.n], fc.compute_frame(fr).labels)
            assert (labels[k, fr.n:] == -1).all()


def test_xdmf_cli_refuses_an_existing_radius_sidecar(run, capsys):
    assert main(["xdmf", str(run.path), "--no-chains"]) == 0
    capsys.readouterr()
    (run.path.parent / "v.xdmf").unlink()
    assert main(["xdmf", str(run.path), "--no-chains"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "v.grains.h5" in err and "--overwrite" in err


@pytest.mark.parametrize("drum", [True, False])
def test_gsd_frames_carry_their_own_grains(tmp_path, capsys, drum):
    hoomd = pytest.importorskip("gsd.hoomd", reason="gsd is not installed")
    run = write_variable_run(tmp_path / "v.h5", drum=drum)
    out = tmp_path / "v.gsd"
    assert main(["export", "gsd", str(run.path), "--out", str(out)]) == 0
    assert "frames of 6–12 grains" in capsys.readouterr().out
    with RunFile(run.path) as rf, hoomd.open(str(out), "r") as traj:
        assert len(traj) == 5
        frames = [rf.frame(k) for k in range(5)]
        for k, g in enumerate(traj):
            f = frames[k]
            assert g.particles.N == len(IDS[k]) == f.n
            np.testing.assert_array_equal(g.log["particles/id"], IDS[k])
            np.testing.assert_array_equal(g.particles.diameter,
                                          (2 * f.radius).astype(np.float32))
            np.testing.assert_array_equal(g.particles.mass, f.mass.astype(np.float32))
            np.testing.assert_array_equal(g.log["particles/pressure"], f.pressure)
            assert int(g.bonds.group.max()) < f.n
        box = traj[0].configuration.box[:2]
    if drum:
        np.testing.assert_array_equal(box, [8.0, 8.0])
    else:  # every grain of every frame inside the box
        pos = np.concatenate([f.position for f in frames])
        rad = np.concatenate([f.radius for f in frames])
        assert (np.abs(pos) + rad[:, None] < 0.5 * box).all()


def test_lammps_export_of_a_frame_is_refused_in_one_line(run, tmp_path, capsys):
    assert main(["export", "lammps", "--from-run", str(run.path), "--frame", "-1",
                 "--out", str(tmp_path / "deck")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "v.h5" in err and "break" in err
    assert not (tmp_path / "deck").exists()
