"""XDMF sidecar for a run file, so ParaView (or VisIt) opens a run directly.

``write_xdmf("runs/x.h5")`` writes ``runs/x.xdmf`` next to the run: an XDMF 3 temporal collection
with one polyvertex grid per **committed** frame. Every grid references the run's HDF5 datasets
(no data is copied): geometry ``XY`` from ``/particles/grains/position/value`` (one hyperslab per
frame; ParaView pads z = 0), and point attributes ``radius`` (cm), ``pressure`` (dyn), ``omega``
(rad/s, if recorded) and ``chain`` (force-chain label, −1 for no chain).

Chain labels are not part of the run file: the caller computes them (``tmill xdmf`` uses
:class:`tmill.analysis.chains.ForceChains` with the paper's rule) and passes them as
:class:`ChainLabels`; they are stored in a second sidecar ``x.chains.h5`` (dataset
``/chain_label``, (F, N) int32), which the XDMF references too. This module reads and writes
files only and imports nothing from the analysis. Paths in the XDMF are relative (file names
only), so the three files can be moved together.

In ParaView: File → Open → x.xdmf (reader "Xdmf3ReaderS" or "XDMF Reader"), then a "Point
Gaussian" representation with "Scale by array" = radius and "Gaussian radius" = 1 shows the discs
at their true size. Needs h5py, numpy and xml.etree only.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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


@dataclass(frozen=True)
class ChainLabels:
    """Force-chain labels computed by the caller, for the ``chain`` attribute.

    ``labels``: (F, N) int, the label of every grain in the first F committed frames (0 = the
    longest chain, −1 = none); ``attrs``: what made them (e.g. the rule's ``threshold`` in dyn,
    ``alignment``, ``criterion`` and a ``description``), stored as attributes of the dataset in
    the order given.
    """

    labels: np.ndarray
    attrs: Mapping[str, Any] = field(default_factory=dict)


def check_targets(run: str | os.PathLike, out: str | os.PathLike | None = None, *,
                  overwrite: bool = False, chains: bool = True) -> Path:
    """Refuse (one-line OutputError) what :func:`write_xdmf` would replace without
    ``overwrite``, or an XDMF outside the run's directory; returns the XDMF path. Call it before
    computing chain labels, so a refusal costs nothing."""
    run = Path(run)
    out = Path(out) if out is not None else xdmf_path(run)
    for t in [out] + ([chains_path(run)] if chains else []):
        if t.exists() and not overwrite:
            raise OutputError(f"{t}: already exists; pass --overwrite to replace it")
    if out.resolve().parent != run.resolve().parent:
        # References are file names relative to the XDMF, so it must sit beside the run.
        raise OutputError(f"{out}: the XDMF must be written in the run's directory {run.parent}")
    return out


def write_chain_labels(out: Path, chains: ChainLabels, run_name: str) -> tuple[int, ...]:
    """Write ``chains`` into ``out`` (dataset ``/chain_label``, int32, its attributes and the
    run's file name); returns the dataset's shape (F, N)."""
    labels = np.asarray(chains.labels).astype(np.int32, copy=False)
    with h5py.File(out, "w") as f:
        ds = f.create_dataset(CHAIN.lstrip("/"), data=labels)
        for k, v in chains.attrs.items():
            ds.attrs[k] = v
        ds.attrs["run"] = run_name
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
               overwrite: bool = False, chains: ChainLabels | None = None) -> Path:
    """Write the XDMF sidecar of ``run`` (default ``RUN.xdmf``); returns its path.

    With ``chains`` (labels of the run's frames) and a run that recorded contacts, the labels go
    to ``RUN.chains.h5`` and appear as the ``chain`` attribute. Only committed frames are listed
    (with ``chains``, at most as many as were labelled), so the sidecar of a run still being
    written (or killed) is valid; write it again to extend it.
    """
    run = Path(run)
    out = check_targets(run, out, overwrite=overwrite, chains=chains is not None)
    cpath = chains_path(run)
    with RunFile(run) as rf:
        f = rf._f
        nf, n = rf.n_frames, rf.n
        shapes = {q: (f[path].shape, f[path].dtype) for q, path in
                  (("position", POSITION), ("pressure", PRESSURE), ("radius", RADIUS))}
        if "omega" in rf.quantities:
            shapes["omega"] = (f[OMEGA].shape, f[OMEGA].dtype)
        chain_shape = None
        if chains is not None and rf.has_contacts and nf > 0:
            nf = min(nf, len(chains.labels))
            chain_shape = write_chain_labels(cpath, chains, run.name)
        times = rf.time.copy()
        steps = rf.step.copy()
        scene_name = str(rf.meta.get("scene_name", run.stem))
    root = _document(run.name, scene_name, times[:nf], steps[:nf], n, shapes,
                     (cpath.name, chain_shape) if chain_shape is not None else None)
    tmp = out.with_name(out.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(b'<?xml version="1.0" ?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n')
        fh.write(ET.tostring(root, encoding="utf-8"))
        fh.write(b"\n")
    os.replace(tmp, out)
    return out


def _document(name: str, scene_name: str, times: np.ndarray, steps: np.ndarray, n: int,
              shapes: dict[str, tuple[tuple[int, ...], np.dtype]],
              chain: tuple[str, tuple[int, ...]] | None) -> ET.Element:
    """The XDMF tree: one polyvertex grid per frame of ``times`` (s) and ``steps``, referring
    to the run file ``name`` (datasets of ``shapes``) and, with ``chain``, the labels file."""
    root = ET.Element("Xdmf", Version="3.0")
    domain = ET.SubElement(root, "Domain")
    series = ET.SubElement(domain, "Grid", Name=scene_name, GridType="Collection",
                           CollectionType="Temporal")
    ET.SubElement(series, "Information", Name="source", Value=name)
    for k in range(len(times)):
        g = ET.SubElement(series, "Grid", Name=f"frame_{k:05d}", GridType="Uniform")
        ET.SubElement(g, "Time", Value=repr(float(times[k])))
        ET.SubElement(g, "Information", Name="step", Value=str(int(steps[k])))
        ET.SubElement(g, "Topology", TopologyType="Polyvertex", NumberOfElements=str(n),
                      NodesPerElement="1")
        geo = ET.SubElement(g, "Geometry", GeometryType="XY")
        _frame_slab(geo, k, name, POSITION, *shapes["position"])
        a = ET.SubElement(g, "Attribute", Name="radius", AttributeType="Scalar", Center="Node")
        _hdf(a, name, RADIUS, *shapes["radius"])
        a = ET.SubElement(g, "Attribute", Name="pressure", AttributeType="Scalar", Center="Node")
        _frame_slab(a, k, name, PRESSURE, *shapes["pressure"])
        if "omega" in shapes:
            a = ET.SubElement(g, "Attribute", Name="omega", AttributeType="Scalar", Center="Node")
            _frame_slab(a, k, name, OMEGA, *shapes["omega"])
        if chain is not None:
            a = ET.SubElement(g, "Attribute", Name="chain", AttributeType="Scalar", Center="Node")
            _frame_slab(a, k, chain[0], CHAIN, chain[1], np.dtype(np.int32))
    ET.indent(root, space=" ")
    return root
