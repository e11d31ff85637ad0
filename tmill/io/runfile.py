"""The run file: one HDF5 file per run, laid out as H5MD 1.1 (see docs/file-format.md).

Writing appends one frame at a time: every dataset of the frame grows by its rows, the rows are
written with the shared ``step`` dataset (fill value -1) last, and the file is flushed once. A
frame that fails half-way is cut off again before anything else is written, so every flushed
state has ``step``, ``time`` and every ``value`` of equal length. Frame ``k`` is committed once
``step`` holds a non-negative entry ``k``; ``RunFile`` (tmill.io.reader, re-exported here) also
ignores rows past the shortest dataset, as files of earlier versions may have them. A run with
breakage is written in the variable-N layout of tmill.io.variable. Needs h5py and numpy only (no
Taichi).
"""

from __future__ import annotations

import contextlib
import os
import resource
from pathlib import Path

import h5py
import numpy as np

from tmill import __version__
from tmill.errors import OutputError, RunFileError
from tmill.frame import Collisions, Frame
from tmill.io import collisions as events_io
from tmill.io import variable as var_io
from tmill.io.h5md import (
    CONTACT_FIELDS,
    GRAIN_SERIES,
    GRAIN_STATIC,
    GRAINS,
    OBSERVABLES,
    SPECIES,
    conform,
)
from tmill.io.parameters import RunMeta, write_parameters
from tmill.io.parameters import scene_json as scene_json  # re-exported: callers import it here
from tmill.io.reader import RunFile as RunFile  # re-exported: callers import it here

__all__ = ["FRAME_CHUNK", "GRAINS", "OBSERVABLES", "RunFile", "RunMeta", "RunWriter",
           "check_writable", "scene_json"]

#: Frames per chunk of the per-frame scalar datasets.
FRAME_CHUNK = 256


def check_writable(path: Path, overwrite: bool) -> None:
    """Refuse an existing output (without ``overwrite``) or an unwritable directory."""
    if path.exists() and not overwrite:
        raise OutputError(f"{path}: already exists; pass --overwrite to replace it or choose --out")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{path}: directory {parent} does not exist; create it or choose --out")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"{path}: directory {parent} is not writable; choose another --out")


class RunWriter:
    """Appends frames to a new run file.

    ``quantities`` names the per-grain series to record (``position`` and ``pressure`` always);
    ``contacts`` says whether to record the contact list. ``static`` holds time-independent grain
    arrays ``radius``, ``mass``, ``inertia`` (N,) and, for scenes with species, ``species`` (N,)
    int. ``variable``: a run with breakage, whose grains change between frames (the layout of
    tmill.io.variable): ``static`` then holds the initial grains, ids 0..N−1, and every frame
    its ``ids``, ``breakages`` and ``fines_mass``. Use as a context manager or call
    :meth:`close`.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        meta: RunMeta,
        static: dict[str, np.ndarray],
        quantities: tuple[str, ...] = tuple(GRAIN_SERIES),
        contacts: bool = True,
        overwrite: bool = False,
        versions: dict[str, str] | None = None,
        collisions: bool = False,
        wear_bins: int = 0,
        variable: bool = False,
    ) -> None:
        self.path = Path(path)
        check_writable(self.path, overwrite)
        unknown = set(quantities) - set(GRAIN_SERIES)
        if unknown:
            raise ValueError(f"unknown quantities {sorted(unknown)}")
        self.quantities = tuple(
            q for q in GRAIN_SERIES if q in set(quantities) | {"position", "pressure"}
        )
        self.contacts = contacts
        n = int(static["radius"].shape[0])
        self.n = n
        try:
            self._f = h5py.File(self.path, "w")
        except OSError as exc:
            raise OutputError(
                f"{self.path}: cannot create ({exc.strerror or exc}); check the path"
            ) from None
        versions = versions or {}
        write_parameters(self._f, meta, versions)
        grains = self._f.create_group(GRAINS)
        if variable:
            var_io.create_tables(grains, static)
        else:
            for name in GRAIN_STATIC:
                grains.create_dataset(name, data=np.asarray(static[name], dtype=np.float64))
            if SPECIES in static:
                grains.create_dataset(SPECIES, data=np.asarray(static[SPECIES], dtype=np.int32))
        self._frames = 0
        self._create_series(grains, n, variable)
        self._grains = var_io.VariableGrains.create(self._f, n, FRAME_CHUNK) if variable else None
        self._contacts: dict[str, h5py.Dataset] = {}
        if contacts:
            self._create_contacts(n)
        self._events = (events_io.CollisionSeries.create(self._f, n, FRAME_CHUNK) if collisions
                        else None)
        self._wear = self._create_wear(wear_bins) if wear_bins else None
        conform(self._f, versions.get("tmill", __version__))
        self._f.flush()

    def _create_series(self, grains: h5py.Group, n: int, variable: bool = False) -> None:
        """The shared step/time pair, hard-linked into every time-series group (H5MD allows
        this; ``step`` is written last in each append, so it is the commit marker), the
        per-grain series and the observables. Their units are set by :func:`conform`."""
        f = self._f
        self._step = f.create_dataset(
            "/frames/step", shape=(0,), maxshape=(None,), dtype="i8", chunks=(FRAME_CHUNK,),
            fillvalue=-1)
        self._time = f.create_dataset(
            "/frames/time", shape=(0,), maxshape=(None,), dtype="f8", chunks=(FRAME_CHUNK,),
            fillvalue=np.nan)
        self._series: dict[str, h5py.Dataset] = {}
        for name in self.quantities:
            tail, dtype, _ = GRAIN_SERIES[name]
            g = grains.create_group(name)
            if variable:
                ds = var_io.create_wide(g, n, tail, dtype, np.nan)
            else:
                ds = g.create_dataset("value", shape=(0, n, *tail), maxshape=(None, n, *tail),
                                      dtype=dtype, chunks=(1, n, *tail))
            g["step"] = self._step
            g["time"] = self._time
            self._series[name] = ds
        self._obs: dict[str, h5py.Dataset] = {}
        for name in OBSERVABLES:
            g = f.create_group(f"/observables/{name}")
            ds = g.create_dataset("value", shape=(0,), maxshape=(None,), dtype="f8",
                                  chunks=(FRAME_CHUNK,))
            g["step"] = self._step
            g["time"] = self._time
            self._obs[name] = ds

    def _create_wear(self, bins: int) -> h5py.Dataset:
        """``/wear/sliding``: per frame, the sliding work per wear bin since the measurement
        began (erg; bins as in docs/file-format.md), sharing the frames' step and time."""
        g = self._f.create_group("/wear/sliding")
        g.attrs["description"] = ("Σ|F_N||g_t|Δt per shell sector (counter-clockwise from "
                                  "the drum frame's +x), then per lifter bar and edge")
        g["step"] = self._step
        g["time"] = self._time
        return g.create_dataset("value", shape=(0, bins), maxshape=(None, bins), dtype="f8",
                                chunks=(FRAME_CHUNK, bins))

    def _create_contacts(self, n: int) -> None:
        cg = self._f.create_group("contacts")
        cg.attrs["description"] = (
            "ragged per-frame contact lists: frame k is rows offset[k]:offset[k+1]; "
            "j = -1 drum wall, j = -2-k straight wall k"
        )
        # About two frames' contacts per chunk: small runs stay small, large ones stream.
        rows = int(min(65536, max(1024, 4 * n)))
        for name, (dtype, _) in CONTACT_FIELDS.items():
            ds = cg.create_dataset(name, shape=(0,), maxshape=(None,), dtype=dtype,
                                   chunks=(rows,))
            self._contacts[name] = ds
        self._offset = cg.create_dataset(
            "offset", shape=(1,), maxshape=(None,), dtype="i8", chunks=(FRAME_CHUNK,), data=[0]
        )

    @classmethod
    def reopen(cls, path: str | os.PathLike, frames: int) -> RunWriter:
        """Reopen an interrupted run file for appending, truncated to ``frames`` frames (every
        dataset is cut to them, so the lengths agree again). A file of an earlier version gets the
        current H5MD metadata and unit strings; the rows it keeps are not rewritten."""
        self = cls.__new__(cls)
        self.path = Path(path)
        try:
            self._f = h5py.File(self.path, "a")
        except OSError as exc:
            raise RunFileError(f"{self.path}: cannot reopen for --resume ({exc})") from None
        f = self._f
        self._step, self._time = f["/frames/step"], f["/frames/time"]
        grains = f[GRAINS]
        self.n = int(grains["radius"].shape[0])
        self.quantities = tuple(q for q in GRAIN_SERIES if q in grains)
        self._series = {q: grains[q]["value"] for q in self.quantities}
        self._obs = {k: f[f"/observables/{k}/value"] for k in OBSERVABLES}
        self.contacts = "contacts" in f
        self._contacts = {}
        if self.contacts:
            self._contacts = {k: f["contacts"][k] for k in CONTACT_FIELDS}
            self._offset = f["contacts/offset"]
        self._events = events_io.CollisionSeries.of(f)
        self._wear = f["/wear/sliding/value"] if "wear" in f else None
        self._grains = var_io.VariableGrains.of(f)
        self._truncate(frames)
        self._frames = frames
        conform(f, __version__)
        f["parameters"].attrs["status"] = "running"
        f.flush()
        return self

    @property
    def frames(self) -> int:
        """Committed frames: those written and flushed whole."""
        return self._frames

    def _per_frame(self) -> tuple[h5py.Dataset, ...]:
        """The datasets with one row per frame (``step`` and ``time`` once: they are shared)."""
        wear = () if self._wear is None else (self._wear,)
        grains = () if self._grains is None else self._grains.per_frame()
        return (*self._series.values(), *grains, *self._obs.values(), *wear, self._time,
                self._step)

    def _resize(self, frames: int, rows: int, event_rows: int = 0,
                extent: var_io.Extent | None = None) -> None:
        """Every dataset to ``frames`` frames, the contact lists to ``rows`` rows and the
        events to ``event_rows``, a variable run's widths, id tables and breakage rows to
        ``extent``; datasets already at that length are not touched."""
        sized = [(ds, frames) for ds in self._per_frame()]
        if self.contacts:
            sized += [(self._offset, frames + 1)]
            sized += [(ds, rows) for ds in self._contacts.values()]
        if self._events is not None:
            sized += self._events.sized(frames, event_rows)
        for ds, length in sized:
            if ds.shape[0] != length:
                ds.resize(length, axis=0)
        if self._grains is not None and extent is not None:
            self._grains.fit(frames, extent)

    def _truncate(self, frames: int) -> None:
        """Cut every dataset back to ``frames`` committed frames."""
        rows = int(self._offset[frames]) if self.contacts else 0
        events = self._events.rows_at(frames) if self._events is not None else 0
        extent = self._grains.extent(frames) if self._grains is not None else None
        self._resize(frames, rows, events, extent)

    def _room(self) -> float:
        """Bytes the file may still grow by: free disk space, and the process's file-size limit."""
        st = os.statvfs(self.path.parent if str(self.path.parent) else ".")
        room = float(st.f_bavail * st.f_frsize)
        soft, _hard = resource.getrlimit(resource.RLIMIT_FSIZE)
        if soft != resource.RLIM_INFINITY:
            room = min(room, float(soft - self.path.stat().st_size))
        return room

    def _check_room(self, frame: Frame, k: int) -> None:
        # HDF5 cannot recover from a write that runs out of space mid-flush (the file's stored
        # end lies beyond its real size and it no longer opens), so stop *before* a frame that
        # might not fit: the chunks this frame allocates (exactly: uncompressed chunks are
        # allocated whole) plus slack for metadata.
        grow = [(ds, 1) for ds in self._per_frame()]
        if self.contacts:
            grow += [(ds, len(frame.contacts)) for ds in self._contacts.values()]
            grow.append((self._offset, 1))
        if self._events is not None:
            grow += self._events.growth(len(frame.collisions or ()))
        wide: dict[str, int] = {}
        if self._grains is not None:
            # A variable run's rows are written whole: ⌈W / chunk width⌉ chunks each.
            width = self._grains.next_extent(k, frame).width
            wide = {ds.name: width for ds in self._grains.widened()}
            grow += self._grains.growth(k, frame)
        need = 32 << 10
        for ds, rows in grow:
            c0 = ds.chunks[0]
            new_chunks = -(-(ds.shape[0] + rows) // c0) - -(-ds.shape[0] // c0)
            if wide and ds.name in wide:
                new_chunks *= -(-wide[ds.name] // ds.chunks[1])
            need += new_chunks * int(np.prod(ds.chunks)) * ds.dtype.itemsize
        room = self._room()
        if room < need:
            raise OutputError(
                f"{self.path}: writing frame {k} failed: only {room / 1e6:.2f} MB left (disk "
                f"full or file-size limit); frames 0..{k - 1} are intact"
            )

    def append(self, frame: Frame, observables: dict[str, float]) -> None:
        """Write one frame and flush. ``observables`` has a value for each name in OBSERVABLES
        (a variable run's ``n_grains`` and ``fines_mass`` come from the frame itself, which must
        carry ``ids``, strictly ascending: ValueError before anything is written otherwise).

        Raises OutputError, before writing anything, when the frame might not fit on the disk.
        A frame that fails part-way (any exception) is cut off again, so the file keeps equal
        lengths and ``frames`` stays the committed count.
        """
        k = self._frames
        self._check_room(frame, k)
        try:
            self._write(frame, observables, k)
            self._f.flush()
        except BaseException as exc:
            with contextlib.suppress(Exception):
                self._truncate(k)
            if isinstance(exc, (OSError, RuntimeError)):  # h5py: RuntimeError from a flush
                raise OutputError(
                    f"{self.path}: writing frame {k} failed ({exc}); frames 0..{k - 1} are "
                    "intact (disk full or file size limit?)"
                ) from None
            raise
        if self._grains is not None:
            self._grains.commit(k + 1, self._grains.next_extent(k, frame))
        self._frames = k + 1

    def _write(self, frame: Frame, observables: dict[str, float], k: int) -> None:
        """Frame ``k``'s rows: every dataset grows first, ``step`` is written last."""
        start = int(self._offset[k]) if self.contacts else 0
        end = start + (len(frame.contacts) if self.contacts else 0)
        events = Collisions.empty() if frame.collisions is None else frame.collisions
        event_end = (self._events.rows_at(k) + len(events)) if self._events is not None else 0
        extent = None if self._grains is None else self._grains.next_extent(k, frame)
        self._resize(k + 1, end, event_end, extent)
        if self._grains is not None:
            self._grains.write(k, frame, extent)  # its series, ids, id tables and events
        else:
            for name, ds in self._series.items():
                ds[k] = getattr(frame, name)
        for name, ds in self._obs.items():
            ds[k] = observables.get(name, np.nan)
        if self._wear is not None:
            self._wear[k] = frame.wear
        if self.contacts:
            for name, ds in self._contacts.items():
                ds[start:end] = getattr(frame.contacts, name)
            self._offset[k + 1] = end
        if self._events is not None:
            nan2 = (np.nan, np.nan)
            self._events.write(k, events, (*(frame.dissipated or nan2),
                                           *(frame.open_dissipation or nan2)))
        self._time[k] = frame.time
        self._step[k] = frame.step

    def close(self, status: str = "complete") -> None:
        if self._f.id.valid:
            try:
                # A no-op unless a failed frame could not be cut off when it failed.
                with contextlib.suppress(Exception):
                    self._truncate(self._frames)
                self._f["parameters"].attrs["status"] = status
            finally:
                self._f.close()

    def abandon(self, status: str = "failed") -> None:
        """Close after a write error: best effort, never raises (the disk may be full)."""
        with contextlib.suppress(Exception):
            self.close(status)

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close("complete" if exc_type is None else "interrupted")
