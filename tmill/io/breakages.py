"""The run file's breakage events: ``/breakage``, written by runs with ``[breakage]``.

Ragged per frame, as ``/collisions``, with two tables: frame k's events (the grains that broke
after frame k − 1 and by frame k) are rows ``event_offset[k]:event_offset[k+1]`` of one dataset
per event field of :class:`tmill.frame.Breakages` (``step``, ``parent``, ``parent_radius``,
``parent_mass``, ``fines_mass``, ``energy``), and their pieces rows
``piece_offset[k]:piece_offset[k+1]`` of one dataset per piece field (``piece_event``,
``piece_id``, ``piece_radius``, ``piece_mass``). ``piece_event`` holds the event's row in the
file's whole event table, so a reader of frames a … b−1 subtracts ``event_offset[a]``. Written
and truncated with the frame (see tmill.io.runfile); needs h5py and numpy only.
"""

from __future__ import annotations

import h5py
import numpy as np

from tmill.frame import Breakages
from tmill.io.h5md import ENERGY, LENGTH, MASS, set_unit

GROUP = "breakage"
UNITS = {"parent_radius": LENGTH, "parent_mass": MASS, "fines_mass": MASS, "energy": ENERGY,
         "piece_radius": LENGTH, "piece_mass": MASS}
#: Rows per chunk of the event and piece tables: breakage events are rare next to contacts.
ROWS = 1024


class BreakageSeries:
    """The datasets of ``/breakage`` in an open run file, for :class:`RunWriter`."""

    def __init__(self, group: h5py.Group) -> None:
        self.events = {name: group[name] for name, _ in Breakages.EVENT_FIELDS}
        self.pieces = {name: group[name] for name, _ in Breakages.PIECE_FIELDS}
        self.event_offset = group["event_offset"]
        self.piece_offset = group["piece_offset"]

    @classmethod
    def of(cls, f: h5py.File) -> BreakageSeries | None:
        """The file's series, or None if it records no breakage."""
        return cls(f[GROUP]) if GROUP in f else None

    @classmethod
    def create(cls, f: h5py.File, frame_chunk: int) -> BreakageSeries:
        g = f.create_group(GROUP)
        g.attrs["description"] = (
            "grains that broke, ragged per frame: frame k's events broke after frame k-1 and "
            "by frame k, rows event_offset[k]:event_offset[k+1]; their pieces rows "
            "piece_offset[k]:piece_offset[k+1], piece_event the event's row in this table, "
            "piece_id -1 for a fine")
        for name, dtype in Breakages.EVENT_FIELDS + Breakages.PIECE_FIELDS:
            ds = g.create_dataset(name, shape=(0,), maxshape=(None,), dtype=dtype,
                                  chunks=(ROWS,))
            if name in UNITS:
                set_unit(ds, UNITS[name])
        for name in ("event_offset", "piece_offset"):
            g.create_dataset(name, shape=(1,), maxshape=(None,), dtype="i8",
                             chunks=(frame_chunk,), data=[0])
        return cls(g)

    def sized(self, frames: int, events: int, pieces: int) -> list[tuple[h5py.Dataset, int]]:
        """Each dataset with the length it has at ``frames`` frames of ``events`` events and
        ``pieces`` pieces."""
        return ([(self.event_offset, frames + 1), (self.piece_offset, frames + 1)]
                + [(ds, events) for ds in self.events.values()]
                + [(ds, pieces) for ds in self.pieces.values()])

    def growth(self, events: int, pieces: int) -> list[tuple[h5py.Dataset, int]]:
        """The rows each dataset grows by for a frame of ``events`` events and ``pieces``
        pieces."""
        return ([(self.event_offset, 1), (self.piece_offset, 1)]
                + [(ds, events) for ds in self.events.values()]
                + [(ds, pieces) for ds in self.pieces.values()])

    def rows_at(self, frames: int) -> tuple[int, int]:
        """(events, pieces) written by ``frames`` frames."""
        return int(self.event_offset[frames]), int(self.piece_offset[frames])

    def write(self, k: int, table: Breakages) -> None:
        """Frame ``k``'s rows (the datasets already sized for them)."""
        a, p = self.rows_at(k)
        b, q = a + len(table), p + table.pieces
        for name, ds in self.events.items():
            ds[a:b] = getattr(table, name)
        for name, ds in self.pieces.items():
            value = np.asarray(getattr(table, name))
            # The event's row in the whole table, so any range of frames can be read alone.
            ds[p:q] = value + a if name == "piece_event" else value
        self.event_offset[k + 1] = b
        self.piece_offset[k + 1] = q


def committed_frames(f: h5py.File) -> int:
    """Frames whose events and pieces are all written (the offsets' and the shortest field's
    bound)."""
    g = f[GROUP]
    valid = []
    for offset, fields in (("event_offset", Breakages.EVENT_FIELDS),
                           ("piece_offset", Breakages.PIECE_FIELDS)):
        off = g[offset][...]
        rows = min(g[name].shape[0] for name, _ in fields)
        valid.append(min(int(np.searchsorted(off, rows, side="right")) - 1, off.shape[0] - 1))
    return min(valid)


def read_breakages(f: h5py.File, start: int, stop: int) -> Breakages:
    """The events of frames ``start`` … ``stop − 1``, ``piece_event`` counted from the first
    of them (as :meth:`Breakages.concat` numbers them)."""
    g = f[GROUP]
    a, b = int(g["event_offset"][start]), int(g["event_offset"][stop])
    p, q = int(g["piece_offset"][start]), int(g["piece_offset"][stop])
    out = {name: np.asarray(g[name][a:b], dtype=t) for name, t in Breakages.EVENT_FIELDS}
    out.update({name: np.asarray(g[name][p:q], dtype=t) for name, t in Breakages.PIECE_FIELDS})
    out["piece_event"] = out["piece_event"] - a
    return Breakages(**out)
