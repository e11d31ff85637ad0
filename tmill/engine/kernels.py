"""The fused kernels of one simulation, specialised with ``ti.static`` on what its scene uses.

One step, in this fixed order: predict every grain → if some grain moved more than 0.45 × skin
since the last build, rebuild the Verlet list at the predicted positions → forces (grain pairs,
drum, straight walls, gravity), with the crossing correction for contacts that started or ended
since the previous force evaluation (contacts/crossing.py; ``x_prev`` holds the positions of
that evaluation) → correct every grain → guards (NaN; overlaps are checked where they are
computed). Inside one call the corrector of a step and the predictor of the next run in one pass
over the grains. ``advance`` runs K such steps in one serial kernel call: at N ≲ 10⁴ on a CPU
the ~20 µs launch cost of a kernel would otherwise dominate, and a serial loop makes the force
summation order, hence the result, bitwise reproducible. Large N and GPUs take the parallel step
instead (parallel/), built from the same Taichi functions (``Kernels.parts``); its frames and
start-up still use the serial ``measure`` and ``run`` here.

Frame quantities (pressure, contact list) come from ``measure``, which evaluates the same force
routine at the current state without touching the integration state, so recording frames does
not change the trajectory.
"""

# No "from __future__ import annotations": Taichi reads kernel annotations as objects.

from collections.abc import Callable
from dataclasses import dataclass

import taichi as ti

from tmill.engine.access import GrainAccess, make_access
from tmill.engine.boundaries import Boundaries, make_boundaries
from tmill.engine.collisions import EventRecorder, make_recorder
from tmill.engine.contacts import ContactLaw, make_contact_law
from tmill.engine.forces import Forces, make_forces
from tmill.engine.integrators import Integrator, make_integrator
from tmill.engine.neighbours import Neighbours, make_neighbours
from tmill.engine.spec import Spec
from tmill.engine.state import FAULT_LIST, State, live_count
from tmill.engine.stepping import Stepping, make_stepping


@dataclass(frozen=True)
class StepParts:
    """The Taichi functions of one scene's step, by what they own: the parallel step composes
    its own kernels from them."""

    access: GrainAccess
    integrator: Integrator
    contact: ContactLaw
    boundaries: Boundaries
    neighbours: Neighbours
    forces: Forces
    stepping: Stepping
    events: EventRecorder | None = None


def make_parts(spec: Spec, st: State) -> StepParts:
    access = make_access(spec, st)
    integ = make_integrator(spec, st)
    contact = make_contact_law(spec, st)
    events = make_recorder(spec, st, access) if spec.collisions else None
    bounds = make_boundaries(spec, st, access, contact, events)
    nb = make_neighbours(spec, st, bounds.near_drum)
    return StepParts(access=access, integrator=integ, contact=contact, boundaries=bounds,
                     neighbours=nb,
                     forces=make_forces(spec, st, access, integ, contact, bounds, events),
                     stepping=make_stepping(spec, st, access, integ, nb), events=events)


class Kernels:
    """Compiled entry points: ``advance(K, Ω, step0) -> steps done``, ``measure(Ω, step)``,
    ``rebuild(keep_slots=False)``, ``initialise(Ω)`` (the first, third and fourth share one
    kernel) and ``read_contacts(m, i, j, F_N, F_T)`` (the records ``measure`` wrote)."""

    def __init__(self, spec: Spec, st: State) -> None:
        self.parts = make_parts(spec, st)
        run, measure, read_contacts = _make_kernels(spec, st, self.parts)
        self.advance = lambda nsteps, omega, step0: run(0, nsteps, omega, step0)
        self.read_contacts = read_contacts
        self.initialise = lambda omega: run(1, 0, omega, 0)
        self.rebuild = lambda keep_slots=False: run(3 if keep_slots else 2, 0, 0.0, 0)
        self.measure = measure


def _make_kernels(spec: Spec, st: State, parts: StepParts) -> tuple[Callable, ...]:
    dt = spec.dt
    live = live_count(spec, st)
    crossings = spec.crossing_correction
    rebuild_d2 = spec.rebuild_d2
    valid_d2 = (0.5 * spec.skin) ** 2  # the list is exact up to skin/2
    q = st.q
    pos, record_fault = parts.access.pos, parts.access.record_fault
    rebuild, displacement2 = parts.neighbours.rebuild, parts.neighbours.displacement2
    touched, forces = parts.neighbours.touched, parts.forces.forces
    acceleration = parts.stepping.acceleration
    predict_all, correct_all = parts.stepping.predict_all, parts.stepping.correct_all
    add_step_sums = parts.stepping.add_step_sums
    events = parts.events
    recording = events is not None
    # A step may end every contact it starts with: stop while that many rows are free.
    events_limit = spec.event_capacity - spec.events_per_step

    @ti.func
    def room():
        return st.n_events[None] <= events_limit

    @ti.kernel
    def run(mode: ti.i32, nsteps: ti.i32, omega: ti.f64, step0: ti.i64) -> ti.i32:
        """mode 0: ``nsteps`` steps numbered from ``step0`` at drum speed ``omega`` (rad/s);
        1: start the scheme with the true initial accelerations in q₂ (higher orders zero);
        2: build the list; 3: build it keeping the slot order (no spatial sort). Returns
        the steps done (fewer than ``nsteps`` after a fault, or when the event buffer is
        nearly full). One kernel for all, so the force routine is compiled (and loaded from
        Taichi's cache) once."""
        ti.loop_config(serialize=True)
        for _ in range(1):
            st.steps_done[None] = 0
            maxd2 = 0.0
            if mode == 0:
                maxd2 = predict_all()
            elif mode == 1:
                for i in range(live()):
                    st.x_prev[i] = pos(i)
                if ti.static(crossings):  # the list's flags follow x_prev
                    for i in range(live()):
                        for s in range(st.nb_start[i], st.nb_start[i + 1]):
                            st.nb_touch[s] = touched(i, st.nb_list[s])
            else:
                maxd2 = 2.0 * rebuild_d2 + 1.0
            full = False
            for s in range(nsteps if mode == 0 else 1):
                go = st.fault[None] == 0
                if ti.static(recording):
                    go = go and not full
                if go or mode >= 2:
                    step = step0 + s
                    if maxd2 > rebuild_d2:
                        rebuild(mode != 3)
                    if mode <= 1:
                        torque, power_n, power_t = forces(step, omega, False)
                        if mode == 1:
                            for i in range(live()):
                                q[2, i] = 0.5 * dt * dt * acceleration(i)
                            if ti.static(recording):
                                events.clear()  # not a step: the first step begins them
                        else:
                            add_step_sums(torque, omega, power_n, power_t)
                            more = s < nsteps - 1
                            if ti.static(recording):
                                # Stop before predicting a step the buffer may not hold.
                                full = not room()
                                more = more and not full
                            maxd2 = correct_all(step, more)
                            st.steps_done[None] += 1
        return st.steps_done[None]

    @ti.kernel
    def measure(omega: ti.f64, step: ti.i64):
        ti.loop_config(serialize=True)
        for _ in range(1):
            for i in range(live()):
                if displacement2(i) > valid_d2:
                    record_fault(FAULT_LIST, step, i, 0.0)
            forces(step, omega, True)

    @ti.kernel
    def read_contacts(m: ti.i32, ci: ti.types.ndarray(), cj: ti.types.ndarray(),
                      fn: ti.types.ndarray(), ft: ti.types.ndarray()):
        """The first ``m`` contact records into (m,) arrays: reading whole fields would
        copy their capacity (7.3 million records, 175 MB, at N = 10⁵) at every frame."""
        for k in range(m):
            ci[k] = st.c_i[k]
            cj[k] = st.c_j[k]
            fn[k] = st.c_fn[k]
            ft[k] = st.c_ft[k]

    return run, measure, read_contacts
