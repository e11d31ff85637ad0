"""The XDMF sidecar (tmill.io.xdmf, ``tmill xdmf``): well-formed XML whose every HDF DataItem
names a dataset that exists with the stated shape and type, committed frames only."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

from helpers import row_frame, write_run
from tmill.analysis import ForceChains
from tmill.cli import main
from tmill.commands.xdmf import chain_labels
from tmill.io import RunFile
from tmill.io.xdmf import ChainLabels, chains_path, write_xdmf

RADIUS = np.full(5, 0.1)


def frames(n: int) -> list[dict]:
    return [row_frame(5000.0 if k % 2 == 0 else 800.0, y=-3.0 + 0.01 * k) for k in range(n)]


def check_references(xdmf: Path) -> list[ET.Element]:
    """Parse ``xdmf``; assert every HDF DataItem points at an existing dataset of its shape.
    Returns the per-frame grids."""
    root = ET.parse(xdmf).getroot()  # raises on malformed XML
    assert root.tag == "Xdmf" and root.get("Version") == "3.0"
    items = root.iter("DataItem")
    n_hdf = 0
    for item in items:
        if item.get("Format") != "HDF":
            continue
        n_hdf += 1
        name, path = item.text.strip().split(":", 1)
        assert "/" not in name, "references must be relative to the XDMF"
        with h5py.File(xdmf.parent / name, "r") as f:
            assert path in f, (name, path)
            ds = f[path]
            assert tuple(int(d) for d in item.get("Dimensions").split()) == ds.shape, path
            kind = "Int" if np.issubdtype(ds.dtype, np.integer) else "Float"
            assert item.get("NumberType") == kind
            assert int(item.get("Precision")) == ds.dtype.itemsize
    assert n_hdf > 0
    for slab in root.iter("DataItem"):
        if slab.get("ItemType") != "HyperSlab":
            continue
        sel, src = list(slab)
        start, stride, count = np.array(sel.text.split(), dtype=int).reshape(3, -1)
        shape = tuple(int(d) for d in src.get("Dimensions").split())
        assert len(start) == len(shape) and (start + (count - 1) * stride < shape).all()
        assert tuple(int(d) for d in slab.get("Dimensions").split()) == tuple(c for c in count[1:])
    collection = root.find("Domain/Grid")
    assert collection.get("GridType") == "Collection"
    assert collection.get("CollectionType") == "Temporal"
    return collection.findall("Grid")


def test_sidecar_references_existing_datasets(tmp_path):
    run = write_run(tmp_path / "rows.h5", frames(6), RADIUS)
    out = write_xdmf(run, chains=chain_labels(run))
    assert out == tmp_path / "rows.xdmf"
    grids = check_references(out)
    assert len(grids) == 6
    times = [float(g.find("Time").get("Value")) for g in grids]
    with RunFile(run) as rf:
        assert times == list(rf.time)
        first = rf.frame(0)
    g0 = grids[0]
    assert g0.find("Topology").get("TopologyType") == "Polyvertex"
    assert g0.find("Topology").get("NumberOfElements") == "5"
    assert g0.find("Geometry").get("GeometryType") == "XY"
    names = {a.get("Name") for a in g0.findall("Attribute")}
    assert names == {"radius", "pressure", "omega", "chain"}
    # The chain labels in the sidecar are the analysis' labels of each frame.
    with h5py.File(chains_path(run), "r") as f:
        labels = f["chain_label"][...]
    assert labels.shape == (6, 5)
    np.testing.assert_array_equal(labels[0], ForceChains().compute_frame(first).labels)
    assert (labels[0] >= 0).any()


def test_only_committed_frames_and_no_contacts(tmp_path):
    run = write_run(tmp_path / "cut.h5", frames(4), RADIUS, status="running", contacts=False,
                    quantities=("position", "pressure"))
    with h5py.File(run, "a") as f:  # a frame being written: data resized, step still −1
        f["/frames/step"].resize(5, axis=0)
        f["/particles/grains/position/value"].resize(5, axis=0)
    assert chain_labels(run) is None  # no contacts: nothing to label
    out = write_xdmf(run)
    grids = check_references(out)
    assert len(grids) == 4
    assert {a.get("Name") for a in grids[0].findall("Attribute")} == {"radius", "pressure"}
    assert not chains_path(run).exists()


def test_cli_refuses_to_overwrite_then_overwrites(tmp_path, capsys):
    run = write_run(tmp_path / "rows.h5", frames(2), RADIUS)
    assert main(["xdmf", str(run)]) == 0
    assert "rows.xdmf" in capsys.readouterr().out
    assert main(["xdmf", str(run)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--overwrite" in err
    assert main(["xdmf", str(run), "--overwrite", "--no-chains"]) == 0
    check_references(tmp_path / "rows.xdmf")


def test_labels_of_fewer_frames_list_only_those(tmp_path):
    # A run that grew after its frames were labelled: the XDMF lists the labelled frames only,
    # so every chain hyperslab stays inside the labels dataset.
    run = write_run(tmp_path / "rows.h5", frames(5), RADIUS)
    full = chain_labels(run)
    grids = check_references(write_xdmf(run, chains=ChainLabels(full.labels[:3], full.attrs)))
    assert len(grids) == 3
    with h5py.File(chains_path(run), "r") as f:
        assert f["chain_label"].shape == (3, 5)
        assert f["chain_label"].attrs["threshold"] == 1000.0
        assert f["chain_label"].attrs["run"] == "rows.h5"


@pytest.mark.cli
def test_io_imports_nothing_from_the_analysis():
    import subprocess
    import sys

    code = ("import sys, tmill.io, tmill.io.runfile, tmill.io.xdmf, tmill.io.checkpoint\n"
            "print(sorted(m for m in sys.modules if m.startswith('tmill.analysis')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("kind", ["missing", "text"])
def test_cli_bad_input_is_one_line(tmp_path, capsys, kind):
    path = tmp_path / "x.h5"
    if kind == "text":
        path.write_text("not hdf5")
    assert main(["xdmf", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
