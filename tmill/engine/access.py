"""A grain's position and the records a step or a frame writes: faults and frame contacts.

Taichi functions over :class:`~tmill.engine.state.State`, shared by the serial and the parallel
step, the force routines and the boundaries.
"""

# No "from __future__ import annotations": Taichi reads ti.template() annotations as objects.

from collections.abc import Callable
from dataclasses import dataclass

import taichi as ti

from tmill.engine.spec import Spec
from tmill.engine.state import FAULT_OVERLAP, State


@dataclass(frozen=True)
class GrainAccess:
    """``pos(i)`` (x, y) in cm; ``record_fault(code, step, i, value)`` keeps a run's first
    fault; ``flag_overlap(step, i, overlap, rmin, par)`` records an overlap beyond the guard;
    ``record_contact(i, j, F_N, F_T)`` appends a frame's contact record (dyn)."""

    pos: Callable
    record_fault: Callable
    flag_overlap: Callable
    record_contact: Callable


def make_access(spec: Spec, st: State) -> GrainAccess:
    q = st.q
    guard = spec.guard_overlap

    @ti.func
    def pos(i):
        return ti.Vector([q[0, i][0], q[0, i][1]])

    @ti.func
    def record_fault(code, step, i, value):
        """Keep the first fault of a run: its code, step, slot and value (overlap ratio)."""
        if st.fault[None] == 0:
            st.fault[None] = code
            st.fault_step[None] = step
            st.fault_grain[None] = i
            st.fault_value[None] = value

    @ti.func
    def flag_overlap(step, i, overlap, rmin, par: ti.template()):
        """Record an overlap beyond the guard (fraction ``guard`` of the smaller radius).
        ``par``: called from the parallel step, whose threads meet faults in no fixed
        order: keep grain i's first one (only grain i's thread writes it) and the lowest
        faulting slot; the parallel step turns them into the record the serial step writes."""
        if overlap > guard * rmin:
            if ti.static(par):
                if st.grain_fault[i] == 0.0:
                    st.grain_fault[i] = overlap / rmin
                ti.atomic_min(st.overlap_first[None], i)
            else:
                record_fault(FAULT_OVERLAP, step, i, overlap / rmin)

    @ti.func
    def record_contact(i, j, fn, ft):
        k = st.n_contacts[None]
        st.c_i[k] = i
        st.c_j[k] = j
        st.c_fn[k] = fn
        st.c_ft[k] = ft
        st.n_contacts[None] = k + 1

    return GrainAccess(pos=pos, record_fault=record_fault, flag_overlap=flag_overlap,
                       record_contact=record_contact)
