"""Runs whose number of grains changes (``[breakage]``): the run file's variable-N layout
(docs/file-format.md, "Runs with breakage").

H5MD 1.1's rule for a varying number of particles: every per-grain ``value`` is (F, W) with W
the widest frame so far (axis 1 grows when a frame has more grains) and a fill value where a
frame has fewer (NaN), and the ``id`` element ``/particles/grains/id/value`` (F, W) int64, fill
−1, says which grain each column holds. A frame's grains are its first n columns, in ascending
id order. The time-independent ``radius``, ``mass``, ``inertia`` (and ``species``) are tables
indexed by id, grown as ids are issued; ``/observables/n_grains`` and ``fines_mass`` (g) are
per-frame observables; ``/breakage`` holds the events (tmill.io.breakages). Needs h5py and
numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import h5py
import numpy as np

from tmill.frame import Breakages, Frame
from tmill.io import breakages as breakage_io
from tmill.io.h5md import GRAIN_SERIES, GRAIN_STATIC, GRAINS, MASS, SPECIES, set_unit

ID = "id"
#: Per-frame observables of variable runs only: name -> (dtype, unit).
OBSERVABLES: dict[str, tuple[str, str]] = {"n_grains": ("i8", ""), "fines_mass": ("f8", MASS)}
#: The per-id tables and their fill values (a row never written reads as the fill).
TABLES: dict[str, tuple[str, float]] = {"radius": ("f8", np.nan), "mass": ("f8", np.nan),
                                         "inertia": ("f8", np.nan), SPECIES: ("i4", -1)}
#: Ids per chunk of the per-id tables.
ID_CHUNK = 1024
#: Frames read at once when the extent of a file's first frames is recomputed (on --resume).
BLOCK = 64


def is_variable(f: h5py.File) -> bool:
    """Whether the file is a variable-N run (it has the ``id`` element)."""
    return ID in f[GRAINS]


def create_tables(grains: h5py.Group, static: dict[str, np.ndarray]) -> None:
    """The per-id tables of a new file, rows 0..N0−1 from ``static`` (the initial grains)."""
    for name, (dtype, fill) in TABLES.items():
        if name not in static:
            continue  # species only for scenes with [[species]]
        data = np.asarray(static[name], dtype=dtype)
        grains.create_dataset(name, data=data, maxshape=(None,), chunks=(ID_CHUNK,),
                              fillvalue=fill)


def create_wide(group: h5py.Group, n: int, tail: tuple[int, ...], dtype: str,
                fill: float) -> h5py.Dataset:
    """A per-grain ``value`` (0, n, *tail) that grows in frames and in width, one frame of the
    initial width per chunk (as the fixed-N series)."""
    return group.create_dataset("value", shape=(0, n, *tail), maxshape=(None, None, *tail),
                                dtype=dtype, chunks=(1, max(n, 1), *tail), fillvalue=fill)


@dataclass(frozen=True)
class Extent:
    """What the variable datasets hold after some frames: ``width`` W columns of the per-grain
    series, ``issued`` ids (rows of the per-id tables), ``events`` and ``pieces`` rows of
    ``/breakage``."""

    width: int
    issued: int
    events: int
    pieces: int


def _pad(values: np.ndarray, width: int, fill: float, dtype: str) -> np.ndarray:
    """``values`` (n, ...) in the first n of ``width`` rows, ``fill`` after them."""
    v = np.asarray(values)
    out = np.full((width, *v.shape[1:]), fill, dtype=dtype)
    out[: v.shape[0]] = v
    return out


class VariableGrains:
    """The variable-N datasets of an open run file, for :class:`RunWriter`: the per-grain
    series, the id series, the per-id tables (also held in memory), ``n_grains``,
    ``fines_mass`` and ``/breakage``."""

    def __init__(self, f: h5py.File) -> None:
        grains = f[GRAINS]
        self.series = {q: grains[q]["value"] for q in GRAIN_SERIES if q in grains}
        self.ids = grains[ID]["value"]
        self.initial = int(grains[ID].attrs["initial_grains"])
        self.tables = {name: grains[name] for name in TABLES if name in grains}
        self.table = {name: ds[...] for name, ds in self.tables.items()}
        self.obs = {name: f[f"/observables/{name}/value"] for name in OBSERVABLES}
        self.breakage = breakage_io.BreakageSeries(f[breakage_io.GROUP])
        self._extents = {0: Extent(self.initial, self.initial, 0, 0)}
        self._f = f

    @classmethod
    def of(cls, f: h5py.File) -> VariableGrains | None:
        return cls(f) if is_variable(f) else None

    @classmethod
    def create(cls, f: h5py.File, n: int, frame_chunk: int) -> VariableGrains:
        """The id series, the variable observables and ``/breakage`` of a new file whose
        per-id tables and per-grain series exist (``n`` initial grains, ids 0..n−1)."""
        step, time = f["/frames/step"], f["/frames/time"]
        g = f[GRAINS].create_group(ID)
        g.attrs["initial_grains"] = int(n)
        create_wide(g, n, (), "i8", -1)
        for group in (g, *(f.create_group(f"/observables/{name}") for name in OBSERVABLES)):
            group["step"] = step
            group["time"] = time
        for name, (dtype, unit) in OBSERVABLES.items():
            ds = f[f"/observables/{name}"].create_dataset(
                "value", shape=(0,), maxshape=(None,), dtype=dtype, chunks=(frame_chunk,))
            if unit:
                set_unit(ds, unit)
        breakage_io.BreakageSeries.create(f, frame_chunk)
        return cls(f)

    def per_frame(self) -> tuple[h5py.Dataset, ...]:
        """The datasets of one row per frame besides the per-grain series."""
        return (self.ids, *self.obs.values())

    def widened(self) -> tuple[h5py.Dataset, ...]:
        """The datasets whose axis 1 is the frame's width."""
        return (*self.series.values(), self.ids)

    # -- extents --------------------------------------------------------------------------------
    def extent(self, frames: int) -> Extent:
        """The extent after ``frames`` committed frames: remembered for the frames written here,
        recomputed from the file for a reopened one."""
        if frames not in self._extents:
            self._extents[frames] = self._recount(frames)
        return self._extents[frames]

    def _recount(self, frames: int) -> Extent:
        n = np.asarray(self.obs["n_grains"][:frames], dtype=np.int64)
        width = max(self.initial, int(n.max()) if n.size else 0)
        issued = self.initial
        for a in range(0, frames, BLOCK):
            block = self.ids[a : min(a + BLOCK, frames)]
            if block.size:
                issued = max(issued, int(block.max()) + 1)
        events, pieces = self.breakage.rows_at(frames)
        if pieces:
            issued = max(issued, int(self.breakage.pieces["piece_id"][:pieces].max()) + 1)
        return Extent(width, issued, events, pieces)

    def next_extent(self, k: int, frame: Frame) -> Extent:
        """The extent once frame ``k`` is written; refuses a frame without valid ``ids``."""
        ids = frame.ids
        if ids is None:
            raise ValueError("a run with breakage needs each frame's grain ids (Frame.ids)")
        ids = np.asarray(ids)
        if ids.shape != (frame.n,) or not np.issubdtype(ids.dtype, np.integer):
            raise ValueError(f"Frame.ids must be ({frame.n},) integers, got {ids.shape} "
                             f"{ids.dtype}")
        if ids.size and (ids[0] < 0 or np.any(np.diff(ids) <= 0)):
            raise ValueError("Frame.ids must be non-negative and strictly ascending")
        table = frame.breakages or Breakages.empty()
        prev = self.extent(k)
        top = max(int(ids[-1]) if ids.size else -1,
                  int(np.max(table.piece_id)) if table.pieces else -1)
        return Extent(max(prev.width, frame.n), max(prev.issued, top + 1),
                      prev.events + len(table), prev.pieces + table.pieces)

    def commit(self, frames: int, extent: Extent) -> None:
        self._extents[frames] = extent

    def fit(self, frames: int, extent: Extent) -> None:
        """Axis 1 of the series to ``extent.width``, the per-id tables (on disk and in memory)
        to ``extent.issued`` rows and ``/breakage`` to its rows at ``frames`` frames; axis 0 of
        the per-frame datasets is the writer's."""
        sized = [(ds, extent.issued, 0) for ds in self.tables.values()]
        sized += [(ds, extent.width, 1) for ds in self.widened()]
        sized += [(ds, rows, 0) for ds, rows in
                  self.breakage.sized(frames, extent.events, extent.pieces)]
        for ds, length, axis in sized:
            if ds.shape[axis] != length:
                ds.resize(length, axis=axis)
        for name, values in self.table.items():
            self.table[name] = values[: extent.issued]

    def growth(self, k: int, frame: Frame) -> list[tuple[h5py.Dataset, int]]:
        """The rows each dataset but the per-frame ones grows by for frame ``k``."""
        ext, prev = self.next_extent(k, frame), self.extent(k)
        table = frame.breakages or Breakages.empty()
        grow = [(ds, ext.issued - prev.issued) for ds in self.tables.values()]
        return grow + self.breakage.growth(len(table), table.pieces)

    # -- writing --------------------------------------------------------------------------------
    def write(self, k: int, frame: Frame, extent: Extent) -> None:
        """Frame ``k``'s rows (every dataset already sized by :meth:`fit`): the series and ids
        padded to the width, the rows of the ids it issues, the observables, the events."""
        w = extent.width
        for name, ds in self.series.items():
            ds[k] = _pad(getattr(frame, name), w, np.nan, "f8")
        self.ids[k] = _pad(frame.ids, w, -1, "i8")
        self.obs["n_grains"][k] = frame.n
        self.obs["fines_mass"][k] = np.nan if frame.fines_mass is None else frame.fines_mass
        table = frame.breakages or Breakages.empty()
        lo = self.extent(k).issued
        if extent.issued > lo:
            rows = self._new_rows(frame, table, lo, extent.issued)
            for name, ds in self.tables.items():
                ds[lo:] = rows[name]
                self.table[name] = np.concatenate([self.table[name][:lo], rows[name]])
        self.breakage.write(k, table)

    def _new_rows(self, frame: Frame, table: Breakages, lo: int,
                  hi: int) -> dict[str, np.ndarray]:
        """The per-id rows of ids lo..hi−1: a piece's full size and mass from its event (it may
        still be growing into place in the frame), its inertia I = k m r² with its parent's
        shape factor k = I/(m r²) and its parent's species; an id seen in the frame only
        (none should be) takes the frame's values."""
        rows = {name: np.full(hi - lo, fill, dtype=dtype)
                for name, (dtype, fill) in TABLES.items() if name in self.tables}
        ids = np.asarray(frame.ids, dtype=np.int64)
        seen = ids >= lo
        for name in GRAIN_STATIC:
            value = getattr(frame, name)
            if value is not None:
                rows[name][ids[seen] - lo] = np.asarray(value)[seen]
        pid = np.asarray(table.piece_id, dtype=np.int64)
        new = np.flatnonzero(pid >= lo)
        rows["radius"][pid[new] - lo] = np.asarray(table.piece_radius)[new]
        rows["mass"][pid[new] - lo] = np.asarray(table.piece_mass)[new]
        parent = np.asarray(table.parent, dtype=np.int64)[np.asarray(table.piece_event)[new]]
        # Ascending ids: a piece that broke again in the same interval is done before its own.
        for j in np.argsort(pid[new], kind="stable"):
            self._inherit(rows, int(pid[new[j]]) - lo, int(parent[j]), lo)
        return rows

    def _inherit(self, rows: dict[str, np.ndarray], row: int, parent: int, lo: int) -> None:
        def of(name: str) -> float:
            return rows[name][parent - lo] if parent >= lo else self.table[name][parent]

        if parent < 0 or parent >= lo + rows["radius"].shape[0]:
            return
        shape = of("inertia") / (of("mass") * of("radius") ** 2)
        rows["inertia"][row] = shape * rows["mass"][row] * rows["radius"][row] ** 2
        if SPECIES in rows:
            rows[SPECIES][row] = of(SPECIES)


def present(row: np.ndarray) -> np.ndarray:
    """(W,) bool: the columns of an id row (W,) that hold a grain."""
    return np.asarray(row) >= 0


def committed_frames(f: h5py.File) -> list[int]:
    """The lengths that bound a variable run's committed frames: the id series, the variable
    observables and the complete frames of ``/breakage``."""
    lengths = [f[GRAINS][ID]["value"].shape[0]]
    lengths += [f[f"/observables/{name}/value"].shape[0] for name in OBSERVABLES]
    lengths.append(breakage_io.committed_frames(f))
    return lengths
