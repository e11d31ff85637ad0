"""XDMF sidecar for a run file, so ParaView (or VisIt) opens a run directly.

``write_xdmf("runs/x.h5")`` writes ``runs/x.xdmf`` next to the run: an XDMF 3 temporal collection
with one polyvertex grid per **committed** frame. Every grid references the run's HDF5 datasets
(no data is copied): geometry ``XY`` from ``/particles/grains/position/value`` (one hyperslab per
frame; ParaView pads z = 0), and point attributes ``radius`` (cm), ``pressure`` (dyn), ``omega``
(rad/s, if recorded) and ``chain`` (force-chain label, −1 for no chain).

A run with breakage (a varying number of grains) gets a grid of its own size per frame: frame
k's topology has ``n_grains[k]`` points and its hyperslabs select the first ``n_grains[k]``
columns of the padded series, and the point attribute ``id`` (each grain's stable id) comes
from ``/particles/grains/id/value``. Its radii are stored by id in the run file, which XDMF
cannot look up, so they are written per frame into a third sidecar ``x.grains.h5`` (dataset
``/radius``, (F, W) float64 cm, NaN where a column is empty).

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

from tmill.errors import OutputError, RunFileError
from tmill.io.runfile import GRAINS, RunFile

POSITION = f"{GRAINS}/position/value"
RADIUS = f"{GRAINS}/radius"
PRESSURE = f"{GRAINS}/pressure/value"
OMEGA = f"{GRAINS}/omega/value"
ID = f"{GRAINS}/id/value"
CHAIN = "/chain_label"
FRAME_RADIUS = "/radius"


def xdmf_path(run: str | os.PathLike) -> Path:
    """``RUN.h5`` → ``RUN.xdmf`` (same directory)."""
    p = Path(run)
    return p.with_suffix(".xdmf")


def chains_path(run: str | os.PathLike) -> Path:
    """``RUN.h5`` → ``RUN.chains.h5`` (same directory)."""
    p = Path(run)
    return p.with_name(p.stem + ".chains.h5")


def grains_path(run: str | os.PathLike) -> Path:
    """``RUN.h5`` → ``RUN.grains.h5``, the per-frame radii of a run with breakage."""
    p = Path(run)
    return p.with_name(p.stem + ".grains.h5")


def _variable(run: Path) -> bool:
    """Whether ``run`` is a run with breakage (False for anything unreadable: the XDMF writer
    reports that itself)."""
    try:
        with RunFile(run) as rf:
            return rf.variable
    except RunFileError:
        return False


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
    sides = ([chains_path(run)] if chains else []) + ([grains_path(run)] if _variable(run)
                                                      else [])
    for t in [out] + sides:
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
                dtype: np.dtype, n: int | None = None) -> None:
    """DataItem selecting frame k of an (F, N, ...) dataset (its first ``n`` columns)."""
    rank = len(shape)
    count = (1, *shape[1:]) if n is None else (1, n, *shape[2:])
    slab = ET.SubElement(parent, "DataItem", ItemType="HyperSlab",
                         Dimensions=" ".join(map(str, count[1:])), Type="HyperSlab")
    start = [k] + [0] * (rank - 1)
    sel = f"{' '.join(map(str, start))} {' '.join(['1'] * rank)} {' '.join(map(str, count))}"
    ET.SubElement(slab, "DataItem", Dimensions=f"3 {rank}", NumberType="Int",
                  Format="XML").text = sel
    _hdf(slab, file, path, shape, dtype)


def write_frame_radius(out: Path, rf: RunFile, run_name: str) -> tuple[int, ...]:
    """Write the radius (cm) of every column of a run with breakage's committed frames into
    ``out`` (dataset ``/radius``, (F, W) float64, NaN where a column is empty), looked up by
    id; returns its shape."""
    ids = np.asarray(rf.series("id"), dtype=np.int64)
    radius = np.where(ids >= 0, rf.radius[np.maximum(ids, 0)], np.nan)
    with h5py.File(out, "w") as f:
        ds = f.create_dataset(FRAME_RADIUS.lstrip("/"), data=radius)
        ds.attrs["unit"] = "cm"
        ds.attrs["run"] = run_name
    return radius.shape


def write_xdmf(run: str | os.PathLike, out: str | os.PathLike | None = None, *,
               overwrite: bool = False, chains: ChainLabels | None = None) -> Path:
    """Write the XDMF sidecar of ``run`` (default ``RUN.xdmf``); returns its path.

    With ``chains`` (labels of the run's frames) and a run that recorded contacts, the labels go
    to ``RUN.chains.h5`` and appear as the ``chain`` attribute. Only committed frames are listed
    (with ``chains``, at most as many as were labelled), so the sidecar of a run still being
    written (or killed) is valid; write it again to extend it. A run with breakage also gets
    ``RUN.grains.h5`` (its per-frame radii) and grids of each frame's own size.
    """
    run = Path(run)
    out = check_targets(run, out, overwrite=overwrite, chains=chains is not None)
    cpath, gpath = chains_path(run), grains_path(run)
    with RunFile(run) as rf:
        f = rf._f
        nf, n = rf.n_frames, rf.n
        shapes = {q: (f[path].shape, f[path].dtype) for q, path in
                  (("position", POSITION), ("pressure", PRESSURE), ("radius", RADIUS))}
        if "omega" in rf.quantities:
            shapes["omega"] = (f[OMEGA].shape, f[OMEGA].dtype)
        counts = None
        if rf.variable:  # each frame its own size; the radii per frame, beside the run
            counts = np.asarray(rf.series("n_grains"), dtype=np.int64)
            shapes["id"] = (f[ID].shape, f[ID].dtype)
            shapes["radius"] = (write_frame_radius(gpath, rf, run.name), np.dtype(np.float64))
        chain_shape = None
        if chains is not None and rf.has_contacts and nf > 0:
            nf = min(nf, len(chains.labels))
            chain_shape = write_chain_labels(cpath, chains, run.name)
        times = rf.time.copy()
        steps = rf.step.copy()
        scene_name = str(rf.meta.get("scene_name", run.stem))
    root = _document(run.name, scene_name, times[:nf], steps[:nf], n, shapes,
                     (cpath.name, chain_shape) if chain_shape is not None else None,
                     None if counts is None else (counts, gpath.name))
    tmp = out.with_name(out.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(b'<?xml version="1.0" ?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n')
        fh.write(ET.tostring(root, encoding="utf-8"))
        fh.write(b"\n")
    os.replace(tmp, out)
    return out


def _document(name: str, scene_name: str, times: np.ndarray, steps: np.ndarray, n: int,
              shapes: dict[str, tuple[tuple[int, ...], np.dtype]],
              chain: tuple[str, tuple[int, ...]] | None,
              variable: tuple[np.ndarray, str] | None = None) -> ET.Element:
    """The XDMF tree: one polyvertex grid per frame of ``times`` (s) and ``steps``, referring
    to the run file ``name`` (datasets of ``shapes``) and, with ``chain``, the labels file;
    ``variable``: a run with breakage's grains per frame (F,) and its radius file."""
    root = ET.Element("Xdmf", Version="3.0")
    domain = ET.SubElement(root, "Domain")
    series = ET.SubElement(domain, "Grid", Name=scene_name, GridType="Collection",
                           CollectionType="Temporal")
    ET.SubElement(series, "Information", Name="source", Value=name)
    for k in range(len(times)):
        cols = None if variable is None else int(variable[0][k])
        g = ET.SubElement(series, "Grid", Name=f"frame_{k:05d}", GridType="Uniform")
        ET.SubElement(g, "Time", Value=repr(float(times[k])))
        ET.SubElement(g, "Information", Name="step", Value=str(int(steps[k])))
        ET.SubElement(g, "Topology", TopologyType="Polyvertex",
                      NumberOfElements=str(n if cols is None else cols), NodesPerElement="1")
        geo = ET.SubElement(g, "Geometry", GeometryType="XY")
        _frame_slab(geo, k, name, POSITION, *shapes["position"], cols)
        a = ET.SubElement(g, "Attribute", Name="radius", AttributeType="Scalar", Center="Node")
        if variable is None:
            _hdf(a, name, RADIUS, *shapes["radius"])
        else:
            _frame_slab(a, k, variable[1], FRAME_RADIUS, *shapes["radius"], cols)
        attributes = [("pressure", name, PRESSURE, shapes["pressure"])]
        if "omega" in shapes:
            attributes.append(("omega", name, OMEGA, shapes["omega"]))
        if variable is not None:
            attributes.append(("id", name, ID, shapes["id"]))
        if chain is not None:
            attributes.append(("chain", chain[0], CHAIN, (chain[1], np.dtype(np.int32))))
        for label, file, path, (shape, dtype) in attributes:
            a = ET.SubElement(g, "Attribute", Name=label, AttributeType="Scalar", Center="Node")
            _frame_slab(a, k, file, path, shape, dtype, cols)
    ET.indent(root, space=" ")
    return root
