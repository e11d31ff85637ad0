"""Contact events (``output.collisions``): each contact recorded from first touch to release.

Every contact keeps a running record while it lasts (``State.nb_event`` per list slot,
``State.wall_event`` per grain and boundary; the layout is ``state.EV_*``): the step it began,
the approach and sliding speeds at first touch, its peak overlap and normal force, and the
energy its normal and tangential forces dissipated, step by step as the energy ledger books it
(the crossing corrections included). The step that first finds the pair apart appends the
record to the event buffer (``ev_pair``, ``ev_value``) and clears it. Records follow their pair
to its new slot at a list build (neighbours.py) and their grain through the spatial sort, and
travel in checkpoints. Only steps update records: frames (``measure``) and the start-up do not.

The buffer's row order depends on thread timing in the parallel step; the host sorts each drain
by (end, i, j), which is unique, so the events are the same serial or parallel whenever the
records are — and they are, each written by its contact's own thread. :class:`EventLog` is the
host side: it drains the buffer after every kernel call and holds the events until a frame.
"""

# No "from __future__ import annotations": Taichi reads ti.func annotations as objects.

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import taichi as ti

from tmill.engine.access import GrainAccess
from tmill.engine.spec import Spec
from tmill.engine.state import (
    EV_EN,
    EV_ET,
    EV_FN,
    EV_OVERLAP,
    EV_SIZE,
    EV_START,
    FAULT_EVENTS,
    State,
    live_count,
)
from tmill.frame import Collisions


@dataclass(frozen=True)
class EventRecorder:
    """``touch(r, step, point, overlap, vn, gt, F_N, P_n, P_t) -> r'``: record ``r`` after an
    evaluation that found the contact overlapping (begun if ``r`` is empty, at the contact
    ``point`` (cm); ``vn`` and ``gt`` in cm/s, the powers in erg/s, each for one step);
    ``add(r, P_n, P_t) -> r'``: a crossing correction's dissipation (erg/s for one step);
    ``emit(i, partner, r, step)``: append the contact of slot i with slot ``partner`` (or a
    wall code, < 0) that ``step`` found ended;
    ``clear()``: empty every record and the buffer (the start-up's force evaluation is not a
    step)."""

    touch: Callable
    add: Callable
    emit: Callable
    clear: Callable


def make_recorder(spec: Spec, st: State, access: GrainAccess) -> EventRecorder:
    dt, cap = spec.dt, spec.event_capacity
    nb = max(1, spec.n_boundaries)

    @ti.func
    def touch(r, step, point, overlap, vn, gt, fn, pn, pt):
        if r[EV_START] == 0.0:
            r = ti.Vector([ti.cast(step, ti.f64) + 1.0, -vn, ti.abs(gt), point[0], point[1],
                           0.0, 0.0, 0.0, 0.0])
        r[EV_OVERLAP] = ti.max(r[EV_OVERLAP], overlap)
        r[EV_FN] = ti.max(r[EV_FN], fn)
        r[EV_EN] += pn * dt
        r[EV_ET] += pt * dt
        return r

    @ti.func
    def add(r, pn, pt):
        r[EV_EN] += pn * dt
        r[EV_ET] += pt * dt
        return r

    @ti.func
    def emit(i, partner, r, step):
        k = ti.atomic_add(st.n_events[None], 1)
        if k < cap:
            a = st.ident[i]
            b = partner
            if partner >= 0:
                b = st.ident[partner]
                a, b = ti.min(a, b), ti.max(a, b)
            st.ev_pair[k] = ti.Vector([a, b])
            v = ti.Vector([0.0] * (EV_SIZE + 1))
            v[0] = r[EV_START] - 1.0
            v[1] = ti.cast(step, ti.f64)
            for c in ti.static(range(1, EV_SIZE)):
                v[c + 1] = r[c]
            st.ev_value[k] = v
        else:
            access.record_fault(FAULT_EVENTS, step, i, 0.0)

    @ti.func
    def clear():
        zero = ti.Vector([0.0] * EV_SIZE)
        for s in range(spec.nb_capacity):
            st.nb_event[s] = zero
        for i in range(spec.n):
            for b in ti.static(range(nb)):
                st.wall_event[i, b] = zero
        st.n_events[None] = 0

    return EventRecorder(touch=touch, add=add, emit=emit, clear=clear)


def make_open_energy(spec: Spec, st: State) -> Callable:
    nb = max(1, spec.n_boundaries)
    live = live_count(spec, st)

    @ti.kernel
    def open_energy() -> ti.types.vector(2, ti.f64):
        """What the contacts still open have dissipated so far (normal, tangential; erg): a
        window's events add up to the ledger's dissipation over it plus this at its start,
        minus this at its end. Summed serially, in slot order."""
        total = ti.Vector([0.0, 0.0])
        ti.loop_config(serialize=True)
        for s in range(st.nb_start[live()]):
            r = st.nb_event[s]
            total += ti.Vector([r[EV_EN], r[EV_ET]])
        ti.loop_config(serialize=True)
        for i in range(live()):
            for b in ti.static(range(nb)):
                r = st.wall_event[i, b]
                total += ti.Vector([r[EV_EN], r[EV_ET]])
        return total

    return open_energy


def make_reader(st: State) -> Callable:
    @ti.kernel
    def read(m: ti.i32, pair: ti.types.ndarray(), value: ti.types.ndarray()):
        """The first ``m`` rows of the event buffer into (m, 2) and (m, EV_SIZE + 1) arrays;
        empties it."""
        for k in range(m):
            for c in ti.static(range(2)):
                pair[k, c] = st.ev_pair[k][c]
            for c in ti.static(range(EV_SIZE + 1)):
                value[k, c] = st.ev_value[k][c]
        st.n_events[None] = 0

    return read


class EventLog:
    """The host side: :meth:`drain` after every kernel call moves the buffer's events here
    (sorted by end step, then i, then j); :meth:`take` hands them over (a frame's events)."""

    def __init__(self, spec: Spec, st: State) -> None:
        self._st = st
        self._read = make_reader(st)
        self._open = make_open_energy(spec, st)
        self._parts: list[Collisions] = []

    def open_energy(self) -> tuple[float, float]:
        """Energy dissipated so far by the contacts still open (normal, tangential; erg)."""
        v = self._open()
        return float(v[0]), float(v[1])

    def drain(self, ids: np.ndarray | None = None, keep: bool = True) -> Collisions | None:
        """Move the buffer's events here (if ``keep``) and return them, by scene index (None
        when there were none). ``ids``: where grains break, the stable id of each scene
        index; the kept events then name their grains by id."""
        m = int(self._st.n_events[None])
        if m == 0:
            return None
        pair = np.empty((m, 2), np.int32)
        value = np.empty((m, EV_SIZE + 1), np.float64)
        self._read(m, pair, value)
        order = np.lexsort((pair[:, 1], pair[:, 0], value[:, 1]))
        pair, value = pair[order], value[order]
        # Columns: start, end, then the record's fields from EV_VN on, in Collisions' order.
        cols = {name: value[:, c].copy() for c, (name, _) in enumerate(Collisions.FIELDS[4:], 2)}
        batch = Collisions(i=pair[:, 0].copy(), j=pair[:, 1].copy(),
                           start=value[:, 0].astype(np.int64),
                           end=value[:, 1].astype(np.int64), **cols)
        if keep:
            kept = batch
            if ids is not None:
                # Ids ascend with the scene index, so i < j still holds.
                j = batch.j
                kept = Collisions(**{**{f: getattr(batch, f) for f, _ in Collisions.FIELDS},
                                     "i": ids[batch.i].astype(np.int32),
                                     "j": np.where(j >= 0, ids[np.maximum(j, 0)], j)
                                     .astype(np.int32)})
            self._parts.append(kept)
        return batch

    def append(self, events: Collisions) -> None:
        """Keep ``events`` (ended on the host, e.g. with a grain that broke) with the rest;
        they end after every event kept so far."""
        if len(events):
            self._parts.append(events)

    def take(self) -> Collisions:
        """The events ended since the last ``take`` (or :meth:`load`), and forget them."""
        out = Collisions.concat(self._parts)
        self._parts = []
        return out

    def pending(self) -> Collisions:
        """The events not taken yet (kept)."""
        out = Collisions.concat(self._parts)
        self._parts = [out] if len(out) else []
        return out

    def load(self, events: Collisions) -> None:
        """Replace the pending events (a checkpoint's)."""
        self._parts = [events] if len(events) else []
