"""Cell binning (two-pass counting sort) and the half Verlet list, as Taichi functions.

The list holds each pair (i, j) with |r_i − r_j| < R_i + R_j + skin at the time of the build
(positions saved in ``x_ref``) exactly once, under one of its two grains (half stencil). It
stays exact while no grain has moved more than skin/2 since then; the kernels check that after
every prediction and rebuild when needed. This build is serial and scans cells in a fixed order,
so the list — and with it the order of force summation — is a deterministic function of
``x_ref`` and the slot order; the parallel step's build (parallel/build.py) produces the same
list slot for slot.

With ``spatial_sort`` every :data:`SORT_EVERY`-th build (counting all builds of the run) also
moves the grains into cell order (the counting sort's output, stable within a cell): a grain's
partners then sit a few slots away in memory, not anywhere among N (docs/model.md). Between
sorts grains move less than a cell, so the order stays nearly sorted. ``ident[k]`` is the
scene's index of the grain in slot k; :class:`~tmill.engine.simulation.Simulation` maps every
result back through it. A build that keeps the slot order (``may_sort`` false) from a
checkpoint's slots and ``x_ref`` reproduces its list exactly, whether or not the build it
replaces sorted (a stable sort of sorted slots keeps them).
"""

# No "from __future__ import annotations": Taichi reads ti.template() annotations as objects.

from collections.abc import Callable
from dataclasses import dataclass

import taichi as ti

from tmill.engine.spec import Spec
from tmill.engine.state import EV_SIZE, FAULT_CAPACITY, State, live_count

#: Builds per spatial sort: moving every grain's state is a large part of a build, and grains
#: move less than skin/2 per build (docs/model.md).
SORT_EVERY = 4


@dataclass(frozen=True)
class Neighbours:
    """The list's Taichi functions. ``cell_of(x) -> (cx, cy)``; ``rebuild(may_sort)`` bins,
    maybe sorts, and builds the list at the current positions; ``displacement2(i)`` is grain
    i's squared displacement since the build (cm²); ``touched(i, j) -> i8`` says whether two
    grains overlapped at ``x_prev``; ``partners`` and ``permute`` are the pieces the parallel
    build reuses; ``near_drum`` is the drum's flag for the build (None without a drum)."""

    cell_of: Callable
    rebuild: Callable
    displacement2: Callable
    touched: Callable
    partners: Callable
    permute: Callable
    near_drum: Callable | None
    keep_springs: Callable | None = None
    carry_springs: Callable | None = None


def make_neighbours(spec: Spec, st: State, near_drum: Callable | None) -> Neighbours:
    """The list's functions for ``spec``; ``near_drum(i) -> i8`` (from the drum boundary) is
    stored per grain at every build."""
    cell_of = _make_cell_of(spec)
    permute = _make_permute(spec, st)
    touched = _make_touched(st)
    partners = _make_partners(spec, st, cell_of, touched)
    keep = carry = None
    if spec.history or spec.collisions:
        keep, carry = _make_carry(spec, st)
    rebuild = _make_rebuild(spec, st, cell_of, permute, partners, near_drum, keep, carry)
    q = st.q

    @ti.func
    def displacement2(i):
        d = ti.Vector([q[0, i][0], q[0, i][1]]) - st.x_ref[i]
        return d.dot(d)

    return Neighbours(cell_of=cell_of, rebuild=rebuild, displacement2=displacement2,
                      touched=touched, partners=partners, permute=permute, near_drum=near_drum,
                      keep_springs=keep, carry_springs=carry)


def _make_carry(spec: Spec, st: State) -> tuple[Callable, Callable]:
    """``keep()`` before a build saves the list with its springs and contact records;
    ``carry()`` after it gives every listed pair the spring and record it had, found by the
    grains' scene indices (the build may have sorted the slots, and the half list may now
    name the pair under its other grain, whose ξ_t is the opposite vector: t flips with n;
    a record is the same from either grain). Pairs new to the list start at 0."""
    history, events = spec.history, spec.collisions
    live = live_count(spec, st)

    @ti.func
    def keep():
        for i in range(live() + 1):
            st.old_start[i] = st.nb_start[i]
        for s in range(st.nb_start[live()]):
            st.old_list[s] = st.nb_list[s]
            if ti.static(history):
                st.old_hist[s] = st.nb_hist[s]
            if ti.static(events):
                st.old_event[s] = st.nb_event[s]
        for k in range(live()):
            st.old_slot[st.ident[k]] = k

    @ti.func
    def old_spring(a, b):
        """The spring of old slot a's pair with old slot b, as a's (0 if not listed)."""
        h = ti.Vector([0.0, 0.0])
        for u in range(st.old_start[a], st.old_start[a + 1]):
            if st.old_list[u] == b:
                h = st.old_hist[u]
        return h

    @ti.func
    def old_record(a, b):
        """The contact record of the pair of old slots a and b, listed under either."""
        r = ti.Vector([0.0] * EV_SIZE)
        for u in range(st.old_start[a], st.old_start[a + 1]):
            if st.old_list[u] == b:
                r = st.old_event[u]
        for u in range(st.old_start[b], st.old_start[b + 1]):
            if st.old_list[u] == a:
                r = st.old_event[u]
        return r

    @ti.func
    def carry():
        for i in range(live()):
            oi = st.old_slot[st.ident[i]]
            for s in range(st.nb_start[i], st.nb_start[i + 1]):
                oj = st.old_slot[st.ident[st.nb_list[s]]]
                if ti.static(history):
                    h = old_spring(oi, oj)
                    if h[0] == 0.0 and h[1] == 0.0:
                        h = -old_spring(oj, oi)
                    st.nb_hist[s] = h
                if ti.static(events):
                    st.nb_event[s] = old_record(oi, oj)

    return keep, carry


def _make_cell_of(spec: Spec) -> Callable:
    lo_x, lo_y = spec.grid_lo
    inv_cell = 1.0 / spec.cell
    ncx, ncy = spec.ncx, spec.ncy

    @ti.func
    def cell_of(x):
        # Clamping keeps grains that leave the grid in its border cells: still correct.
        cx = ti.min(ti.max(ti.cast(ti.floor((x[0] - lo_x) * inv_cell), ti.i32), 0), ncx - 1)
        cy = ti.min(ti.max(ti.cast(ti.floor((x[1] - lo_y) * inv_cell), ti.i32), 0), ncy - 1)
        return cx, cy

    return cell_of


def _make_permute(spec: Spec, st: State) -> Callable:
    order = st.order
    q, radius = st.q, st.radius
    history, nb, species = spec.history, max(1, spec.n_boundaries), spec.species
    events = spec.collisions
    live = live_count(spec, st)

    @ti.func
    def permute_into_cell_order(enabled):
        """Slot k receives the grain the counting sort put k-th (``cell_grains[k]``), if
        ``enabled``. The condition is tested inside the loops so that the parallel build can
        call this at a kernel's top level: an ``if`` around the loops would make them one
        serial task."""
        for k in range(live()):
            if not enabled:
                continue
            old = st.cell_grains[k]
            for o in ti.static(range(order)):
                st.q_tmp[o, k] = q[o, old]
            st.grain_tmp[k] = ti.Vector([radius[old], st.mass[old], st.inv_mass[old],
                                         st.inv_inertia[old]])
            st.x_tmp[k] = st.x_prev[old]
            st.ident_tmp[k] = st.ident[old]
            if ti.static(species):
                st.species_tmp[k] = st.species[old]
            if ti.static(history):
                for b in ti.static(range(nb)):
                    st.wall_hist_tmp[k, b] = st.wall_hist[old, b]
            if ti.static(events):
                for b in ti.static(range(nb)):
                    st.wall_event_tmp[k, b] = st.wall_event[old, b]
        for k in range(live()):
            if not enabled:
                continue
            for o in ti.static(range(order)):
                q[o, k] = st.q_tmp[o, k]
            g = st.grain_tmp[k]
            radius[k] = g[0]
            st.mass[k] = g[1]
            st.inv_mass[k] = g[2]
            st.inv_inertia[k] = g[3]
            st.x_prev[k] = st.x_tmp[k]
            st.ident[k] = st.ident_tmp[k]
            if ti.static(species):
                st.species[k] = st.species_tmp[k]
            if ti.static(history):
                for b in ti.static(range(nb)):
                    st.wall_hist[k, b] = st.wall_hist_tmp[k, b]
            if ti.static(events):
                for b in ti.static(range(nb)):
                    st.wall_event[k, b] = st.wall_event_tmp[k, b]
            st.x_ref[k] = ti.Vector([q[0, k][0], q[0, k][1]])
            st.cell_grains[k] = k

    return permute_into_cell_order


def _make_touched(st: State) -> Callable:
    radius = st.radius

    @ti.func
    def touched(i, j):
        """1 if grains i and j overlapped at the previous force evaluation (``x_prev``), else 0;
        the same expression as the force loop's, so the same decision to the bit."""
        dp = st.x_prev[i] - st.x_prev[j]
        rsum = radius[i] + radius[j]
        return ti.cast(1 if dp.dot(dp) < rsum * rsum else 0, ti.i8)

    return touched


def _make_partners(spec: Spec, st: State, cell_of: Callable, touched: Callable) -> Callable:
    ncx, ncy, skin = spec.ncx, spec.ncy, spec.skin
    crossings = spec.crossing_correction
    radius = st.radius

    @ti.func
    def partners(i, k0, write: ti.template(), out: ti.template(), limit,
                 is_list: ti.template()):
        """Count grain i's list partners (at ``x_ref``) and, with ``write``, store them in
        ``out`` from slot ``k0`` on, below slot ``limit``: the Verlet list itself
        (``is_list``: ``st.nb_list``, with its touch flags; a partner beyond the capacity is a
        fault) or a scratch array (the parallel build's). Half stencil: the own cell (partners
        j > i) and four forward cells (all partners), so each pair is listed once, with half
        the distance tests of a full scan. List order: own cell, the cell above (dy = +1),
        then the next column's three cells from dy = −1 up. Cells are numbered column by
        column, so the first two are one run of ``cell_grains`` and the other three another:
        two loops instead of five, with fewer mispredicted loop exits (docs/model.md)."""
        k = k0
        xi = st.x_ref[i]
        ri = radius[i]
        cx, cy = cell_of(xi)
        own = cx * ncy + cy
        own_end = st.cell_start[own + 1]
        for o in ti.static(range(2)):
            lo, hi = 0, 0
            if ti.static(o == 0):
                lo, hi = st.cell_start[own], st.cell_start[own + ti.min(2, ncy - cy)]
            elif cx + 1 < ncx:
                col = (cx + 1) * ncy
                lo = st.cell_start[col + ti.max(cy - 1, 0)]
                hi = st.cell_start[col + ti.min(cy + 2, ncy)]
            for s in range(lo, hi):
                j = st.cell_grains[s]
                if ti.static(o > 0) or s >= own_end or j > i:
                    cut = ri + radius[j] + skin
                    d = xi - st.x_ref[j]
                    if d.dot(d) < cut * cut:
                        if ti.static(write):
                            if k < limit:
                                out[k] = j
                                if ti.static(crossings and is_list):
                                    st.nb_touch[k] = touched(i, j)
                            elif ti.static(is_list):
                                if st.fault[None] == 0:
                                    st.fault[None] = FAULT_CAPACITY
                                    st.fault_grain[None] = i
                        k += 1
        return k - k0

    return partners


def _make_rebuild(spec: Spec, st: State, cell_of: Callable, permute: Callable,
                  partners: Callable, near_drum: Callable | None, keep: Callable | None,
                  carry: Callable | None) -> Callable:
    ncx, ncy = spec.ncx, spec.ncy
    capacity, sort = spec.nb_capacity, spec.spatial_sort
    live = live_count(spec, st)
    q = st.q
    has_near, springs = near_drum is not None, keep is not None
    grows = spec.list_grows

    @ti.func
    def rebuild(may_sort):
        """Bin the grains, sort them into cell order if ``may_sort`` and it is a sorting build
        (see the module's docstring), and build the list at the current positions (the
        pairs keeping their springs, for laws with history)."""
        if ti.static(springs):
            keep()
        for c in range(ncx * ncy):
            st.cell_count[c] = 0
        for i in range(live()):
            x = ti.Vector([q[0, i][0], q[0, i][1]])
            st.x_ref[i] = x
            cx, cy = cell_of(x)
            st.cell_count[cx * ncy + cy] += 1
        running = 0
        for c in range(ncx * ncy):
            st.cell_start[c] = running
            running += st.cell_count[c]
            st.cell_count[c] = 0  # reused as the fill cursor of the second pass
        st.cell_start[ncx * ncy] = running
        for i in range(live()):
            cx, cy = cell_of(st.x_ref[i])
            c = cx * ncy + cy
            st.cell_grains[st.cell_start[c] + st.cell_count[c]] = i
            st.cell_count[c] += 1
        if ti.static(sort):
            permute(may_sort and st.rebuilds[None] % SORT_EVERY == 0)
        k = 0
        for i in range(live()):
            st.nb_start[i] = k
            k += partners(i, k, True, st.nb_list, capacity, True)
            if ti.static(has_near):
                st.near_drum[i] = near_drum(i)
        st.nb_start[live()] = ti.min(k, capacity)
        if ti.static(grows):
            if k > capacity:
                st.fault_value[None] = ti.cast(k, ti.f64)  # the length it needed (sizing.py)
        if ti.static(springs):
            carry()
        st.rebuilds[None] += 1

    return rebuild
