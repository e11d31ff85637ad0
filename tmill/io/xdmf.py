"""XDMF sidecar for a run file, so ParaView (or VisIt) opens a run directly.

``write_xdmf("runs/x.h5")`` writes ``runs/x.xdmf`` next to the run: an XDMF 3 temporal collection
with one polyvertex grid per **committed** frame. Every grid references the run's HDF5 datasets
(no data is copied): geometry ``XY`` from ``/particles/grains/position/value`` (one hyperslab per
frame; ParaView pads z = 0), and point attributes ``radius`` (cm), ``pressure`` (dyn), ``omega``
(rad/s, if recorded) and ``chain`` (force-chain label, −1 for no chain).

Chain labels are not part of the run file; when the run recorded contacts they are computed with
:class:`tmill.analysis.ForceChains` (the paper's rule, docs/analysis.md) and stored in a second
sidecar ``x.chains.h5`` (dataset ``/chain_label``, (F, N) int32), which the XDMF references too.
Paths in the XDMF are relative (file names only), so the three files can be moved together.

In ParaView: File → Open → x.xdmf (reader "Xdmf3ReaderS" or "XDMF Reader"), then a "Point
Gaussian" representation with "Scale by array" = radius and "Gaussian radius" = 1 shows the discs
at their true size. Needs h5py, numpy and xml.etree only.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np

from tmill.errors import OutputError
from tmill.io.runfile import GRAINS, RunFile

POSITION = f"{GRAINS}/position/value"
RADIUS = f"{GRAINS}/radius"
PRESSURE = f"{GRAINS}/pressure/value"
OMEGA = f"{GRAINS}/omega/value"
CHAIN = "/chain_label"


def xdmf_path(run: str | os.PathLike) -> Path:
    """``RUN.h5`` → ``RUN.xdmf`` (same directory)."""
    p = Path(run)
    return p.with_suffix(".xdmf")


def chains_path(run: str | os.PathLike) -> Path:
    """``RUN.h5`` → ``RUN.chains.h5`` (same directory)."""
    p = Path(run)
    return p.with_name(p.stem + ".chains.h5")


def write_chain_labels(rf: RunFile, out: Path, threshold: float = 1000.0,
                       alignment: float = 0.85, criterion: str = "collinear") -> tuple[int, ...]:
    """Compute the chain label of every grain in every committed frame into ``out``."""
    from tmill.analysis.chains import ForceChains

    fc = ForceChains(threshold=threshold, alignment=alignment, criterion=criterion)
    labels = np.full((rf.n_frames, rf.n), -1, dtype=np.int32)
    for k, frame in enumerate(rf.frames()):
        labels[k] = fc.compute_frame(frame).labels
    with h5py.File(out, "w") as f:
        ds = f.create_dataset(CHAIN.lstrip("/"), data=labels)
        ds.attrs["description"] = ("force-chain label per frame and grain (0 = longest chain, "
                                   "-1 = none); tmill.analysis.ForceChains")
        ds.attrs["threshold"] = threshold
        ds.attrs["alignment"] = alignment
        ds.attrs["criterion"] = criterion
        ds.attrs["run"] = Path(rf.path).name
    return labels.shape


def _hdf(parent: ET.Element, file: str, path: str, shape: tuple[int, ...], dtype: np.dtype) -> None:
    kind = "Int" if np.issubdtype(dtype, np.integer) else "Float"
    ET.SubElement(parent, "DataItem", Dimensions=" ".join(map(str, shape)), NumberType=kind,
                  Precision=str(np.dtype(dtype).itemsize), Format="HDF").text = f"{file}:{path}"


def _frame_slab(parent: ET.Element, k: int, file: str, path: str, shape: tuple[int, ...],
                dtype: np.dtype) -> None:
    """DataItem selecting frame k of an (F, N, ...) dataset."""
    rank = len(shape)
    count = (1, *shape[1:])
    slab = ET.SubElement(parent, "DataItem", ItemType="HyperSlab",
                         Dimensions=" ".join(map(str, shape[1:])), Type="HyperSlab")
    start = [k] + [0] * (rank - 1)
    sel = f"{' '.join(map(str, start))} {' '.join(['1'] * rank)} {' '.join(map(str, count))}"
    ET.SubElement(slab, "DataItem", Dimensions=f"3 {rank}", NumberType="Int",
                  Format="XML").text = sel
    _hdf(slab, file, path, shape, dtype)


def write_xdmf(run: str | os.PathLike, out: str | os.PathLike | None = None, *,
               overwrite: bool = False, chains: bool = True) -> Path:
    """Write the XDMF sidecar of ``run`` (default ``RUN.xdmf``); returns its path.

    With ``chains`` (default) and a run that recorded contacts, chain labels go to
    ``RUN.chains.h5`` and appear as the ``chain`` attribute. Only committed frames are listed, so
    the sidecar of a run still being written (or killed) is valid; write it again to extend it.
    """
    run = Path(run)
    out = Path(out) if out is not None else xdmf_path(run)
    cpath = chains_path(run)
    targets = [out] + ([cpath] if chains else [])
    for t in targets:
        if t.exists() and not overwrite:
            raise OutputError(f"{t}: already exists; pass --overwrite to replace it")
    if out.resolve().parent != run.resolve().parent:
        # References are file names relative to the XDMF, so it must sit beside the run.
        raise OutputError(f"{out}: the XDMF must be written in the run's directory {run.parent}")
    with RunFile(run) as rf:
        f = rf._f
        nf, n = rf.n_frames, rf.n
        name = run.name
        pos_shape, pos_dtype = f[POSITION].shape, f[POSITION].dtype
        pre_shape, pre_dtype = f[PRESSURE].shape, f[PRESSURE].dtype
        rad_shape, rad_dtype = f[RADIUS].shape, f[RADIUS].dtype
        has_omega = "omega" in rf.quantities
        if has_omega:
            om_shape, om_dtype = f[OMEGA].shape, f[OMEGA].dtype
        chain_shape = None
        if chains and rf.has_contacts and nf > 0:
            chain_shape = write_chain_labels(rf, cpath)
        times = rf.time.copy()
        steps = rf.step.copy()
        scene_name = str(rf.meta.get("scene_name", run.stem))

    root = ET.Element("Xdmf", Version="3.0")
    domain = ET.SubElement(root, "Domain")
    series = ET.SubElement(domain, "Grid", Name=scene_name, GridType="Collection",
                           CollectionType="Temporal")
    ET.SubElement(series, "Information", Name="source", Value=name)
    for k in range(nf):
        g = ET.SubElement(series, "Grid", Name=f"frame_{k:05d}", GridType="Uniform")
        ET.SubElement(g, "Time", Value=repr(float(times[k])))
        ET.SubElement(g, "Information", Name="step", Value=str(int(steps[k])))
        ET.SubElement(g, "Topology", TopologyType="Polyvertex", NumberOfElements=str(n),
                      NodesPerElement="1")
        geo = ET.SubElement(g, "Geometry", GeometryType="XY")
        _frame_slab(geo, k, name, POSITION, pos_shape, pos_dtype)
        a = ET.SubElement(g, "Attribute", Name="radius", AttributeType="Scalar", Center="Node")
        _hdf(a, name, RADIUS, rad_shape, rad_dtype)
        a = ET.SubElement(g, "Attribute", Name="pressure", AttributeType="Scalar", Center="Node")
        _frame_slab(a, k, name, PRESSURE, pre_shape, pre_dtype)
        if has_omega:
            a = ET.SubElement(g, "Attribute", Name="omega", AttributeType="Scalar", Center="Node")
            _frame_slab(a, k, name, OMEGA, om_shape, om_dtype)
        if chain_shape is not None:
            a = ET.SubElement(g, "Attribute", Name="chain", AttributeType="Scalar", Center="Node")
            _frame_slab(a, k, cpath.name, CHAIN, chain_shape, np.dtype(np.int32))
    ET.indent(root, space=" ")
    tmp = out.with_name(out.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(b'<?xml version="1.0" ?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n')
        fh.write(ET.tostring(root, encoding="utf-8"))
        fh.write(b"\n")
    os.replace(tmp, out)
    return out
