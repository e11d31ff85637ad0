"""The force routines: a grain's listed pairs and boundaries, the crossing list, the whole sweep.

Composed from the contact law (contacts/), the boundaries (boundaries/), the integrator's
velocities and the list; shared by the serial step (kernels.py) and the parallel one
(parallel/). Forces on grain i act along n (from the partner to i) and t = (−n_y, n_x).
"""

# No "from __future__ import annotations": Taichi reads ti.template() annotations as objects.

from collections.abc import Callable
from dataclasses import dataclass

import taichi as ti

from tmill.engine.access import GrainAccess
from tmill.engine.boundaries import Boundaries
from tmill.engine.collisions import EventRecorder
from tmill.engine.contacts import ContactLaw
from tmill.engine.integrators import Integrator
from tmill.engine.spec import Spec
from tmill.engine.state import EV_SIZE, State, live_count

TINY = 1e-12


@dataclass(frozen=True)
class Forces:
    """``listed_pair(xi, ri, s)`` and ``pair_kinematics(...)``: a listed pair's distance test and
    kinematics; ``grain_forces(i, step, omega, n_cross, rec, par)``: grain i's pairs and
    boundaries; ``crossing(k, step)``: the crossing correction of crossing-list entry k;
    ``forces(step, omega, rec)``: every grain, serially (see each function's docstring)."""

    listed_pair: Callable
    pair_kinematics: Callable
    grain_forces: Callable
    crossing: Callable
    forces: Callable


def make_forces(spec: Spec, st: State, access: GrainAccess, integ: Integrator,
                contact: ContactLaw, bounds: Boundaries,
                events: EventRecorder | None = None) -> Forces:
    listed_pair, pair_kinematics = _make_pair_geometry(spec, st, access, integ)
    grain_forces = _make_grain_forces(spec, st, access, integ, contact, bounds, listed_pair,
                                      pair_kinematics, events)
    crossing = _make_crossing(spec, st, access, integ, contact, pair_kinematics, events)
    forces = _make_sweep(spec, st, grain_forces, crossing)
    return Forces(listed_pair=listed_pair, pair_kinematics=pair_kinematics,
                  grain_forces=grain_forces, crossing=crossing, forces=forces)


def _make_pair_geometry(spec: Spec, st: State, access: GrainAccess,
                        integ: Integrator) -> tuple[Callable, Callable]:
    radius, mass = st.radius, st.mass
    pos, velocity = access.pos, integ.velocity
    tangential = spec.tangential

    @ti.func
    def listed_pair(xi, ri, s):
        """List slot s of a grain at ``xi`` with radius ``ri`` (cm): the partner j, the
        centre offset d = x_i − x_j and |d|² (cm, cm²), R_i + R_j (cm) and whether the two
        overlap — the one distance test every decision about the pair is taken from."""
        j = st.nb_list[s]
        d = xi - pos(j)
        rsum = ri + radius[j]
        dist2 = d.dot(d)
        return j, d, dist2, rsum, dist2 < rsum * rsum

    @ti.func
    def pair_kinematics(xi, vi, ri, mi, j, d, dist2):
        """Normal n (unit, from j to i), tangent t, overlap (cm), v_n and g_t (cm/s),
        m_eff (g) and R_j (cm) of a pair with centre offset ``d`` = x_i − x_j (cm, |d|² =
        ``dist2``); grain i's position, velocity (v_x, v_y, ω), radius and mass passed in."""
        rj = radius[j]
        rsum = ri + rj
        dist = ti.sqrt(dist2)
        # Coincident centres: any fixed normal keeps the force finite and pushes the pair
        # apart deterministically.
        nrm = ti.Vector([1.0, 0.0])
        if dist > TINY * rsum:
            nrm = d * (1.0 / dist)
        vj = velocity(j)
        mj = mass[j]
        dv = ti.Vector([vi[0] - vj[0], vi[1] - vj[1]])
        t = ti.Vector([-nrm[1], nrm[0]])
        gt = 0.0
        if ti.static(tangential):
            gt = dv.dot(t) - (ri * vi[2] + rj * vj[2])
        return nrm, t, rsum - dist, dv.dot(nrm), gt, mi * mj / (mi + mj), rj

    return listed_pair, pair_kinematics


def _make_grain_forces(spec: Spec, st: State, access: GrainAccess, integ: Integrator,
                       contact: ContactLaw, bounds: Boundaries, listed_pair: Callable,
                       pair_kinematics: Callable, events: EventRecorder | None) -> Callable:
    law, onset, pair_index = contact.law, contact.onset, contact.pair_index
    walls_of = bounds.walls_of
    radius, mass = st.radius, st.mass
    crossings, history = spec.crossing_correction, contact.history > 0
    clamp_kinks = crossings and spec.clamp_normal
    reads_prev = clamp_kinks or bounds.reads_prev
    track = spec.track_dissipation
    recording = events is not None
    touch = events.touch if recording else None
    note_crossing, apart = _make_slot_bookkeeping(st, history, events)

    @ti.func
    def grain_forces(i, step, omega, n_cross, rec: ti.template(), par: ti.template()):
        """Grain i's listed pairs and boundaries at the current q, with ``rec`` for a frame
        (pressures, contact list), else for a step (the list's touch flags kept up to
        date; pairs whose overlap changed sign appended to the crossing list, which holds
        ``n_cross`` pairs so far). The pairs' reactions are added to the partners'
        st.force; grain i's own force starts from st.force[i] (what earlier grains' lists
        added) and is returned — it stays in registers — with the drum torque on i
        (dyn cm), the dissipation rates (erg/s; zero unless the ledger is tracked) and
        the new ``n_cross``. ``par``: see ``GrainAccess.flag_overlap``."""
        xi = access.pos(i)
        xpi = xi
        if ti.static(crossings and not rec and reads_prev):
            xpi = st.x_prev[i]  # (the drum reads it only for grains near it)
        vi = integ.velocity(i)
        ri = radius[i]
        mi = mass[i]
        fi = st.force[i]
        pi = 0.0
        if ti.static(rec):
            pi = st.pressure[i]
        power_n = 0.0
        power_t = 0.0
        for s in range(st.nb_start[i], st.nb_start[i + 1]):
            j, d, dist2, rsum, touching = listed_pair(xi, ri, s)
            if touching:
                nrm, t, overlap, vn, gt, meff, rj = pair_kinematics(xi, vi, ri, mi, j, d, dist2)
                fn, ft, pn, pt = 0.0, 0.0, 0.0, 0.0
                pk = pair_index(i, j)
                if ti.static(history):
                    fn, ft, pn, pt, shear = law(overlap, vn, gt, meff, ri * rj / (ri + rj),
                                                st.nb_hist[s].dot(t), pk)
                    if ti.static(not rec):
                        st.nb_hist[s] = shear * t
                else:
                    fn, ft, pn, pt = law(overlap, vn, gt, meff, pk)
                access.flag_overlap(step, i, overlap, ti.min(ri, rj), par)
                if ti.static(rec):
                    pi += fn
                    st.pressure[j] += fn
                    # F_N and F_T are symmetric under i ↔ j (n and t both flip), so the pair
                    # is stored as (min, max) as the file format promises.
                    access.record_contact(ti.min(i, j), ti.max(i, j), fn, ft)
                if ti.static(clamp_kinks and not rec):
                    dp = xpi - st.x_prev[j]
                    dp2 = dp.dot(dp)
                    if dp2 < rsum * rsum:  # touching before too (else: an onset)
                        dfn, dpn, dft, dpt = onset(overlap, rsum - ti.sqrt(dp2), True, False,
                                                   vn, gt, meff, pk)
                        fn += dfn
                        ft += dft
                        pn += dpn
                        pt += dpt
                if ti.static(recording and not rec):
                    point = xi - (ri - 0.5 * overlap) * nrm
                    st.nb_event[s] = touch(st.nb_event[s], step, point, overlap, vn, gt, fn, pn,
                                           pt)
                f = fn * nrm + ft * t
                fi += ti.Vector([f[0], f[1], -ri * ft])
                # A plain load and store, not +=: in a parallel loop (the "strips" step) a
                # field's += compiles to a compare-and-swap atomic per component.
                st.force[j] = st.force[j] + ti.Vector([-f[0], -f[1], -rj * ft])
                if ti.static(track):
                    power_n += pn
                    power_t += pt
            if ti.static(crossings and not rec):
                n_cross = note_crossing(i, j, s, touching, n_cross)
            if ti.static((history or recording) and not rec and not crossings):
                if not touching:
                    apart(i, j, s, step)
        if ti.static(rec):
            st.pressure[i] = pi
        fi, torque, pn_w, pt_w = walls_of(i, step, omega, xi, xpi, vi, ri, fi, rec, par)
        return fi, torque, power_n + pn_w, power_t + pt_w, n_cross

    return grain_forces


def _make_slot_bookkeeping(st: State, history: bool,
                           events: EventRecorder | None) -> tuple[Callable, Callable]:
    """``note_crossing(i, j, s, touching, n_cross) -> n_cross`` and ``apart(i, j, s, step)``:
    what a list slot keeps besides its pair (touch flag, spring, contact record) as the pair
    touches or not."""
    recording = events is not None
    emit = events.emit if recording else None

    @ti.func
    def forget(s):
        """Zero slot s's spring (read first: most listed pairs are not touching and have none
        to forget, and a load is cheaper than a store)."""
        h = st.nb_hist[s]
        if h[0] != 0.0 or h[1] != 0.0:
            st.nb_hist[s] = ti.Vector([0.0, 0.0])

    @ti.func
    def note_crossing(i, j, s, touching, n_cross):
        """Slot s's pair (i, j) now ``touching`` or not: if that changed since the last
        evaluation, flag it and append it to the crossing list; returns its new length."""
        now = ti.cast(1 if touching else 0, ti.i8)
        if st.nb_touch[s] != now:
            st.nb_touch[s] = now
            st.cross_i[n_cross] = i
            st.cross_j[n_cross] = j
            if ti.static(recording):
                st.cross_s[n_cross] = s  # the event ends in crossing()
            n_cross += 1
            if ti.static(history):
                if not touching:  # a released contact forgets its spring
                    st.nb_hist[s] = ti.Vector([0.0, 0.0])
        return n_cross

    @ti.func
    def apart(i, j, s, step):
        """Slot s's pair found apart, where no crossing list sees releases: a spring it had
        goes, a contact it was in ends."""
        if ti.static(history):
            forget(s)
        if ti.static(recording):
            r = st.nb_event[s]
            if r[0] != 0.0:
                emit(i, j, r, step)
                st.nb_event[s] = ti.Vector([0.0] * EV_SIZE)

    return note_crossing, apart


def _make_crossing(spec: Spec, st: State, access: GrainAccess, integ: Integrator,
                   contact: ContactLaw, pair_kinematics: Callable,
                   events: EventRecorder | None) -> Callable:
    pos, velocity, onset = access.pos, integ.velocity, contact.onset
    radius, mass, pair_index = st.radius, st.mass, contact.pair_index
    # The tangential force's jump (contacts/crossing.py): laws without memory only.
    friction = spec.tangential and contact.history == 0
    recording = events is not None

    @ti.func
    def crossing(k, step):
        """The crossing correction of entry k of the crossing list (a pair whose overlap
        changed sign since the previous force evaluation), added to both grains' st.force;
        returns its normal and tangential dissipation rates (erg/s). With events, the
        correction's dissipation goes to the pair's record, which a release at ``step``
        then emits."""
        i, j = st.cross_i[k], st.cross_j[k]
        xi, vi, ri = pos(i), velocity(i), radius[i]
        d = xi - pos(j)
        dist2 = d.dot(d)
        rsum = ri + radius[j]
        nrm, t, overlap, vn, gt, meff, rj = pair_kinematics(xi, vi, ri, mass[i], j, d, dist2)
        dp = st.x_prev[i] - st.x_prev[j]
        overlap_prev = rsum - ti.sqrt(dp.dot(dp))
        touching = dist2 < rsum * rsum
        fn, pn, ft, pt = onset(overlap, overlap_prev, touching, True, vn, gt, meff,
                               pair_index(i, j))
        if ti.static(recording):
            s = st.cross_s[k]
            r = events.add(st.nb_event[s], pn, pt)
            if touching:
                st.nb_event[s] = r
            else:
                if r[0] != 0.0:
                    events.emit(i, j, r, step)
                st.nb_event[s] = ti.Vector([0.0] * EV_SIZE)
        # Plain loads and stores, as in grain_forces (the strips step calls this in a
        # parallel loop, where += would be an atomic).
        if ti.static(friction):
            f = fn * nrm + ft * t
            st.force[i] = st.force[i] + ti.Vector([f[0], f[1], -ri * ft])
            st.force[j] = st.force[j] + ti.Vector([-f[0], -f[1], -rj * ft])
        else:
            f = fn * nrm  # normal only: no torque
            st.force[i] = st.force[i] + ti.Vector([f[0], f[1], 0.0])
            st.force[j] = st.force[j] + ti.Vector([-f[0], -f[1], 0.0])
        return pn, pt

    return crossing


def _make_sweep(spec: Spec, st: State, grain_forces: Callable, crossing: Callable) -> Callable:
    crossings, track = spec.crossing_correction, spec.track_dissipation
    live = live_count(spec, st)

    @ti.func
    def clear_forces(rec: ti.template()):
        for i in range(live()):
            st.force[i] = ti.Vector([0.0, 0.0, 0.0])
            if ti.static(rec):  # pressures are a frame quantity: not summed while stepping
                st.pressure[i] = 0.0
        if ti.static(rec):
            st.n_contacts[None] = 0

    @ti.func
    def forces(step, omega, rec: ti.template()):
        """Forces and torques (st.force) at the current q; with ``rec`` also the pressures
        and the contact list. Returns the drum torque on the grains (dyn cm) and the
        normal and tangential dissipation rates (erg/s; zero unless the ledger is
        tracked)."""
        clear_forces(rec)
        torque = 0.0
        power_n = 0.0
        power_t = 0.0
        n_cross = 0
        for i in range(live()):
            fi, torque_i, pn_i, pt_i, n_cross = grain_forces(i, step, omega, n_cross, rec, False)
            st.force[i] = fi
            torque += torque_i
            if ti.static(track):
                power_n += pn_i
                power_t += pt_i
        if ti.static(crossings and not rec):
            # The pairs that crossed, in the order found: few per step, kept out of the loop
            # above so its hot path stays as small as without the correction.
            for k in range(n_cross):
                pn, pt = crossing(k, step)
                if ti.static(track):
                    power_n += pn
                    power_t += pt
        return torque, power_n, power_t

    return forces
