"""The cell grid, the Verlet list and its transpose, built in parallel — slot for slot the same
as the serial build of neighbours.py.

Counts are summed with atomics (integers: exact in any order) and turned into offsets by a
blocked prefix sum; slots claimed atomically are then sorted in place — a cell's grains by
index, a grain's transposed entries by list slot — so nothing depends on thread scheduling.
The list itself is written per grain at its offset, in the serial build's order. Call
``build()`` at the top level of a kernel: its loops are the kernel's parallel tasks.
"""

# No "from __future__ import annotations": Taichi reads kernel annotations as objects.

from collections.abc import Callable

import taichi as ti

from tmill.engine.kernels import StepParts
from tmill.engine.neighbours import SORT_EVERY
from tmill.engine.spec import Spec
from tmill.engine.state import FAULT_CAPACITY, State, live_count

#: Elements per block of the prefix sums.
SCAN_BLOCK = 1024
#: Partners per grain kept from the counting search for the list (in the paper's drum a grain
#: lists 2.6 on average and at most 7 at N = 10⁵); a grain with more is searched again.
SCRATCH = 8


class TransposedList:
    """For each grain j, the list slots that name it as the partner (ascending), CSR form."""

    def __init__(self, fb: ti.FieldsBuilder, spec: Spec) -> None:
        n = spec.n
        self.start, self.count, self.slots = ti.field(ti.i32), ti.field(ti.i32), ti.field(ti.i32)
        fb.dense(ti.i, n + 1).place(self.start)
        fb.dense(ti.i, n).place(self.count)
        fb.dense(ti.i, spec.nb_capacity).place(self.slots)


def make_parallel_build(spec: Spec, st: State, parts: StepParts, tr: TransposedList | None,
                        fb: ti.FieldsBuilder):
    """Return the ``build(may_sort)`` Taichi function (grid, permutation, list, and the
    transpose unless ``tr`` is None) and the scratch fields it placed in ``fb``."""
    n, ncells = spec.n, spec.n_cells
    cell_id, nb_count = ti.field(ti.i32), ti.field(ti.i32)
    found = ti.field(ti.i32)  # per grain, its first SCRATCH partners
    blocks = ti.field(ti.i32)
    fb.dense(ti.i, n).place(cell_id, nb_count)
    fb.dense(ti.i, n * SCRATCH).place(found)
    fb.dense(ti.i, (max(ncells, n) + SCAN_BLOCK - 1) // SCAN_BLOCK + 1).place(blocks)
    scan = _make_scan(blocks, serial=spec.parallel == "strips")
    grid = _make_grid(spec, st, parts, scan, cell_id)
    verlet = _make_list(spec, st, parts, scan, nb_count, found)
    has_transpose = tr is not None
    transpose = _make_transpose(spec, st, scan, tr) if has_transpose else None

    keep, carry = parts.neighbours.keep_springs, parts.neighbours.carry_springs
    springs = keep is not None

    @ti.func
    def build(may_sort):
        if ti.static(springs):
            keep()
        grid(may_sort)
        verlet()
        if ti.static(springs):
            carry()
        if ti.static(has_transpose):
            transpose()

    return build, (cell_id, nb_count, found, blocks)


def _make_scan(blocks, serial: bool) -> Callable:
    @ti.func
    def scan(count: ti.template(), start: ti.template(), m: ti.template()):
        """start[k] = Σ_{l<k} count[l] for k ≤ m (``m`` a Python int). Serial on CPUs
        (``serial``): there Taichi gives each thread at least 512 iterations of a parallel
        loop, so the block loops (m / 1024 iterations) would run on one thread anyway, after a
        thread wake-up each."""
        nblocks = ti.static((m + SCAN_BLOCK - 1) // SCAN_BLOCK)
        if ti.static(serial):
            ti.loop_config(serialize=True)
            for _ in range(1):
                running = 0
                for k in range(m):
                    start[k] = running
                    running += count[k]
                start[m] = running
        else:
            blocked_scan(count, start, m, nblocks)

    @ti.func
    def blocked_scan(count: ti.template(), start: ti.template(), m: ti.template(),
                     nblocks: ti.template()):
        for b in range(nblocks):
            total = 0
            for k in range(b * SCAN_BLOCK, ti.min((b + 1) * SCAN_BLOCK, m)):
                total += count[k]
            blocks[b] = total
        ti.loop_config(serialize=True)
        for _ in range(1):
            running = 0
            for b in range(nblocks):
                total = blocks[b]
                blocks[b] = running
                running += total
            start[m] = running
        for b in range(nblocks):
            running = blocks[b]
            for k in range(b * SCAN_BLOCK, ti.min((b + 1) * SCAN_BLOCK, m)):
                start[k] = running
                running += count[k]

    return scan


@ti.func
def sort_range(a: ti.template(), lo, hi):
    """Insertion sort of a[lo:hi] (ranges of a few entries)."""
    for k in range(lo + 1, hi):
        v = a[k]
        m = k
        while m > lo and a[m - 1] > v:
            a[m] = a[m - 1]
            m -= 1
        a[m] = v


def _make_grid(spec: Spec, st: State, parts: StepParts, scan: Callable, cell_id) -> Callable:
    ncells, ncy = spec.n_cells, spec.ncy
    cell_of, permute, pos = parts.neighbours.cell_of, parts.neighbours.permute, parts.access.pos
    sort, live = spec.spatial_sort, live_count(spec, st)

    @ti.func
    def grid(may_sort):
        """Bin the grains at their current positions (atomic counts, a scan, atomic slots
        sorted within each cell) and, on a sorting build, permute them into cell order."""
        for c in range(ncells):
            st.cell_count[c] = 0
        for i in range(live()):
            x = pos(i)
            st.x_ref[i] = x
            cx, cy = cell_of(x)
            cell_id[i] = cx * ncy + cy
            ti.atomic_add(st.cell_count[cell_id[i]], 1)
        scan(st.cell_count, st.cell_start, ncells)
        for c in range(ncells):
            st.cell_count[c] = 0  # the fill cursor
        for i in range(live()):
            c = cell_id[i]
            st.cell_grains[st.cell_start[c] + ti.atomic_add(st.cell_count[c], 1)] = i
        for c in range(ncells):
            sort_range(st.cell_grains, st.cell_start[c], st.cell_start[c + 1])
        if ti.static(sort):
            permute(may_sort and st.rebuilds[None] % SORT_EVERY == 0)

    return grid


def _make_list(spec: Spec, st: State, parts: StepParts, scan: Callable, nb_count,
               found) -> Callable:
    n, capacity, grows = spec.n, spec.nb_capacity, spec.list_grows
    live = live_count(spec, st)
    nb = parts.neighbours
    partners, touched, near_drum = nb.partners, nb.touched, nb.near_drum
    has_near = near_drum is not None
    crossings = spec.crossing_correction

    @ti.func
    def verlet():
        """One search per grain: its first SCRATCH partners are kept, in list order, and
        copied to the list once the offsets are known; a grain with more searches again. A
        list beyond the capacity is the serial build's fault record. Where grains break, the
        free slots count no partners, so the scan over all slots ends at the live ones'."""
        for i in range(n):
            c = 0
            if i < live():
                c = partners(i, i * SCRATCH, True, found, (i + 1) * SCRATCH, False)
            nb_count[i] = c
        scan(nb_count, st.nb_start, n)
        for i in range(live()):
            k0, m = st.nb_start[i], nb_count[i]
            if st.nb_start[i + 1] <= capacity:
                if m <= SCRATCH:
                    for k in range(m):
                        j = found[i * SCRATCH + k]
                        st.nb_list[k0 + k] = j
                        if ti.static(crossings):
                            st.nb_touch[k0 + k] = touched(i, j)
                else:
                    partners(i, k0, True, st.nb_list, capacity, True)
            if ti.static(has_near):
                st.near_drum[i] = near_drum(i)
        ti.loop_config(serialize=True)
        for _ in range(1):
            if st.nb_start[live()] > capacity:
                if st.fault[None] == 0:
                    # The serial build's record: the first grain whose list does not fit.
                    first = 0
                    while st.nb_start[first + 1] <= capacity:
                        first += 1
                    st.fault[None] = FAULT_CAPACITY
                    st.fault_grain[None] = first
                    if ti.static(grows):  # the length it needed (sizing.py)
                        st.fault_value[None] = ti.cast(st.nb_start[live()], ti.f64)
                st.nb_start[live()] = capacity
            st.rebuilds[None] += 1

    return verlet


def _make_transpose(spec: Spec, st: State, scan: Callable, tr: TransposedList) -> Callable:
    n = spec.n

    @ti.func
    def transpose():
        """The transposed list: each grain's slots that name it as the partner, ascending."""
        for j in range(n):
            tr.count[j] = 0
        for s in range(st.nb_start[n]):
            ti.atomic_add(tr.count[st.nb_list[s]], 1)
        scan(tr.count, tr.start, n)
        for j in range(n):
            tr.count[j] = 0
        for s in range(st.nb_start[n]):
            j = st.nb_list[s]
            tr.slots[tr.start[j] + ti.atomic_add(tr.count[j], 1)] = s
        for j in range(n):
            sort_range(tr.slots, tr.start[j], tr.start[j + 1])

    return transpose
