"""Reading run files (:class:`RunFile`; the writer is tmill.io.runfile, the layout
docs/file-format.md), of this version or an earlier one, possibly truncated by a killed run.

Frame ``k`` is committed once ``/frames/step`` holds a non-negative entry ``k``; rows past the
shortest dataset are ignored, as files of earlier versions may have them. A run with breakage
(``run.variable``) has a varying number of grains: each frame carries its grains' stable ids, and
the time-independent tables are indexed by id (tmill.io.variable). Needs h5py and numpy only.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator
from pathlib import Path

import h5py
import numpy as np

from tmill.errors import RunFileError, SceneError
from tmill.frame import Breakages, Collisions, Contacts, Frame
from tmill.io import breakages as breakage_io
from tmill.io import collisions as events_io
from tmill.io import variable as var_io
from tmill.io.h5md import CONTACT_FIELDS, GRAIN_SERIES, GRAINS, OBSERVABLES, SPECIES
from tmill.io.parameters import FORMAT_NAME
from tmill.scene import SceneConfig, resolve


def why(exc: BaseException) -> str:
    """An exception as one short line."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text[:120]


class RunFile:
    """Read access to a run file (possibly truncated by a killed run), of this version or an
    earlier one (same paths; earlier files lack the H5MD box and units module).

    ``n_frames`` counts committed frames; ``truncated`` is True when the writer did not finish
    (status other than ``complete``) — the frames present are still consistent. ``variable``:
    the run has breakage, so its number of grains changes between frames; ``radius``, ``mass``,
    ``inertia`` and ``species_id`` are then tables indexed by grain id (as are the collisions'
    ``i`` and ``j``), while a frame's arrays hold its own grains.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise RunFileError(f"{self.path}: no such file")
        try:
            # No HDF5 file lock: a run still being written can be read; its committed frames
            # are consistent by the write order (see the module docstring).
            self._f = h5py.File(self.path, "r", locking=False)
        except OSError:
            raise RunFileError(
                f"{self.path}: not an HDF5 file (or damaged beyond reading)"
            ) from None
        f = self._f
        try:
            params = f["parameters"].attrs
            if params.get("format") != FORMAT_NAME:
                raise KeyError
            stored = json.loads(params["scene_json"])
        except (KeyError, ValueError, TypeError, RuntimeError):
            self._f.close()
            raise RunFileError(
                f"{self.path}: not a tmill run file (no /parameters format tag)"
            ) from None
        try:
            #: The run's scene, typed as when it was loaded (its grains are in the datasets).
            self.scene: SceneConfig = resolve(stored)
        except SceneError as exc:
            self._f.close()
            raise RunFileError(f"{self.path}: its stored scene does not validate ({exc}); it "
                               "was written by another version of tmill") from None
        try:
            self.meta = {k: (v.decode() if isinstance(v, bytes) else v)
                         for k, v in params.items()}
        except (KeyError, OSError, RuntimeError) as exc:
            self._f.close()
            raise RunFileError(f"{self.path}: damaged run file ({why(exc)}); re-run it or use "
                               "a complete copy") from None
        self.status = str(self.meta.get("status", ""))
        try:
            self._index(f)
        except (KeyError, OSError, ValueError, TypeError, RuntimeError) as exc:
            self._f.close()
            raise RunFileError(f"{self.path}: damaged or incomplete run file ({why(exc)}); "
                               "re-run it or use a complete copy") from None

    def _index(self, f: h5py.File) -> None:
        steps = f["/frames/step"][...]
        committed = int(np.argmax(steps < 0)) if (steps < 0).any() else len(steps)
        # Files of earlier versions may hold rows past the last committed frame (written before
        # its step); the shortest dataset bounds what is complete.
        lengths = [committed, f["/frames/time"].shape[0]]
        grains = f[GRAINS]
        self.quantities = tuple(q for q in GRAIN_SERIES if q in grains)
        lengths += [grains[q]["value"].shape[0] for q in self.quantities]
        obs = f.get("observables", {})
        lengths += [obs[k]["value"].shape[0] for k in OBSERVABLES if k in obs]
        self.has_contacts = "contacts" in f
        if self.has_contacts:
            off = f["contacts/offset"]
            lengths.append(off.shape[0] - 1)
            rows = min(f["contacts"][k].shape[0] for k in CONTACT_FIELDS)
            # Frames whose contact rows were not all written are not committed.
            valid = int(np.searchsorted(off[...], rows, side="right")) - 1
            lengths.append(valid)
        #: Whether the run recorded contact events (``output.collisions``).
        self.has_wear = "wear" in f
        self.has_collisions = events_io.GROUP in f
        if self.has_collisions:
            lengths.append(events_io.committed_frames(f))
        #: Whether the number of grains changes between frames (a run with breakage).
        self.variable = var_io.is_variable(f)
        if self.variable:
            lengths += var_io.committed_frames(f)
        self.n_frames = max(0, min(lengths))
        self.truncated = self.status != "complete"
        self.step = steps[: self.n_frames]
        self.time = f["/frames/time"][: self.n_frames]
        self.radius = grains["radius"][...]
        self.mass = grains["mass"][...]
        self.inertia = grains["inertia"][...]
        #: (N,) int32 each grain's index into ``scene.species`` (zeros for one material); by id
        #: in a variable run (−1 for an id whose row was never written).
        self.species_id = (np.asarray(grains[SPECIES][...], dtype=np.int32) if SPECIES in grains
                           else np.zeros(self.radius.shape[0], dtype=np.int32))
        self.drum_diameter = None if self.scene.mill is None else self.scene.mill.diameter

    def __len__(self) -> int:
        return self.n_frames

    @property
    def n(self) -> int:
        """The number of grains; for a variable run the number of grain ids issued (the length
        of the per-id tables ``radius``, ``mass``, …), not the grains of any one frame
        (``frame(k).n``, ``series("n_grains")``)."""
        return int(self.radius.shape[0])

    @property
    def species_names(self) -> tuple[str, ...]:
        """The species' names by index (:attr:`species_id`); () for a scene of one material."""
        return tuple(s.name for s in self.scene.species)

    @contextlib.contextmanager
    def _reading(self, what: str):
        """Damaged datasets (bad chunks, missing groups) become one-line RunFileErrors; h5py
        reports some damage (a bad heap, a broken link table) as RuntimeError."""
        try:
            yield
        except (KeyError, OSError, ValueError, RuntimeError) as exc:
            raise RunFileError(f"{self.path}: cannot read {what} ({why(exc)}); the file is "
                               "damaged") from None

    def series(self, name: str) -> np.ndarray:
        """Per-grain series (F, N, ...) or observable (F,) by name, committed frames only.

        In a variable run a per-grain series is padded: (F, W, ...) with W the widest frame,
        frame k's grains in its first ``n_grains[k]`` columns (in ascending id order) and NaN
        after them; ``"id"`` (F, W) int64 gives each column's grain id (−1 where absent);
        ``"n_grains"`` (F,) int64 the grains of each frame; ``"fines_mass"`` (F,) g the mass
        that has left as fines since step 0."""
        f = self._f
        if name in GRAIN_SERIES:
            if name not in self.quantities:
                raise RunFileError(f"{self.path}: this run did not record '{name}' (see [output])")
            with self._reading(name):
                return f[GRAINS][name]["value"][: self.n_frames]
        if name in OBSERVABLES:
            with self._reading(name):
                return f[f"/observables/{name}/value"][: self.n_frames]
        if name == var_io.ID or name in var_io.OBSERVABLES:
            self._need_variable(name)
            path = (f"{GRAINS}/{name}/value" if name == var_io.ID
                    else f"/observables/{name}/value")
            with self._reading(name):
                return f[path][: self.n_frames]
        raise KeyError(name)

    def contacts(self, k: int) -> Contacts:
        if not self.has_contacts:
            raise RunFileError(f"{self.path}: this run did not record contacts (output.contacts)")
        with self._reading(f"the contacts of frame {k}"):
            c = self._f["contacts"]
            a, b = int(c["offset"][k]), int(c["offset"][k + 1])
            return Contacts(c["i"][a:b], c["j"][a:b], c["fn"][a:b], c["ft"][a:b])

    def collisions(self, start: int = 0, stop: int | None = None) -> Collisions:
        """The contact events of frames ``start`` … ``stop − 1``: those that ended after frame
        ``start − 1`` (or after the measurement began, for ``start`` = 0) and by frame
        ``stop − 1`` (docs/file-format.md). In a variable run ``i``, ``j`` are grain ids."""
        self._need_collisions()
        stop = self.n_frames if stop is None else min(stop, self.n_frames)
        with self._reading("the collisions"):
            return events_io.read_collisions(self._f, start, max(start, stop))

    def breakages(self, start: int = 0, stop: int | None = None) -> Breakages:
        """The breakage events of frames ``start`` … ``stop − 1`` (those after frame
        ``start − 1`` and by frame ``stop − 1``), ``piece_event`` numbered in the returned
        table (as :meth:`Breakages.concat` numbers them)."""
        self._need_variable("breakage events")
        stop = self.n_frames if stop is None else min(stop, self.n_frames)
        with self._reading("the breakage events"):
            return breakage_io.read_breakages(self._f, start, max(start, stop))

    def dissipation(self) -> np.ndarray:
        """(F, 4) erg: the energy ledger's normal and tangential dissipation since step 0 at
        each frame, then what the contacts open at the frame had dissipated so far (normal,
        tangential); recorded with the collisions."""
        self._need_collisions()
        with self._reading("the dissipation ledger"):
            return events_io.read_dissipation(self._f, self.n_frames)

    def wear(self) -> np.ndarray:
        """(F, B) erg: the sliding work Σ|F_N||g_t|Δt per wear bin (the shell sectors, then
        each lifter bar's edges) since the measurement began, at each frame."""
        if not self.has_wear:
            raise RunFileError(f"{self.path}: this run did not record wear (set output.wear = "
                               "true in the scene and run it again)")
        with self._reading("the wear record"):
            return self._f["/wear/sliding/value"][: self.n_frames]

    def _need_collisions(self) -> None:
        if not self.has_collisions:
            raise RunFileError(f"{self.path}: this run did not record collisions (set "
                               "output.collisions = true in the scene and run it again)")

    def _need_variable(self, what: str) -> None:
        if not self.variable:
            raise RunFileError(f"{self.path}: no {what}: this run has a fixed number of grains "
                               "(its scene has no [breakage]); grain k is column k")

    def frame(self, k: int) -> Frame:
        """Frame ``k`` (negative counts from the end). In a variable run it holds only the
        frame's grains: ``ids``, the per-grain arrays in ascending id order, ``radius``,
        ``mass`` and ``inertia`` looked up by id, the contacts as stored (indices into the
        frame's rows), ``fines_mass`` and the frame's ``breakages``."""
        if not -self.n_frames <= k < self.n_frames:
            raise IndexError(f"frame {k} out of range (file has {self.n_frames})")
        k %= self.n_frames
        with self._reading(f"frame {k}"):
            return self._frame(k)

    def _frame(self, k: int) -> Frame:
        g = self._f[GRAINS]
        rows: np.ndarray | slice = slice(None)
        extra: dict = {}
        radius, mass, inertia = self.radius, self.mass, self.inertia
        if self.variable:
            ids_row = g[var_io.ID]["value"][k]
            rows = var_io.present(ids_row)
            ids = np.asarray(ids_row[rows], dtype=np.int64)
            radius, mass, inertia = radius[ids], mass[ids], inertia[ids]
            extra = {"ids": ids, "breakages": breakage_io.read_breakages(self._f, k, k + 1),
                     "fines_mass": float(self._f["/observables/fines_mass/value"][k])}

        def get(q: str) -> np.ndarray | None:
            return g[q]["value"][k][rows] if q in self.quantities else None

        return Frame(
            step=int(self.step[k]),
            time=float(self.time[k]),
            position=get("position"),
            radius=radius,
            pressure=get("pressure"),
            contacts=self.contacts(k) if self.has_contacts else Contacts.empty(),
            velocity=get("velocity"),
            angle=get("angle"),
            omega=get("omega"),
            mass=mass,
            inertia=inertia,
            drum_diameter=self.drum_diameter,
            drum_omega=float(self._f["/observables/drum_omega/value"][k]),
            wall_torque=float(self._f["/observables/wall_torque/value"][k]),
            wear=self._f["/wear/sliding/value"][k] if self.has_wear else None,
            **extra,
        )

    def frames(self, start: int = 0, stop: int | None = None) -> Iterator[Frame]:
        stop = self.n_frames if stop is None else min(stop, self.n_frames)
        for k in range(start, stop):
            yield self.frame(k)

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> RunFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
