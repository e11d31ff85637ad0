"""The "pairs" parallel step (GPUs): every listed pair's force written to its list slot, then
each grain gathers its force in a fixed order — its own slots, the slots that list it as the
partner (the transposed list, ascending), the boundaries — and is corrected and predicted."""

# No "from __future__ import annotations": Taichi reads kernel annotations as objects.

from collections.abc import Callable

import taichi as ti

from tmill.engine.kernels import StepParts
from tmill.engine.parallel.build import TransposedList
from tmill.engine.parallel.common import BLOCK, StepEnd
from tmill.engine.spec import Spec
from tmill.engine.state import State


def make_pair_scheme(spec: Spec, st: State, f: StepParts, fb: ti.FieldsBuilder, end: StepEnd,
                     tr: TransposedList) -> tuple[Callable, list]:
    """The step kernel ``(omega, step, then_predict)`` and the fields it placed in ``fb``."""
    pair_f = ti.Vector.field(3, ti.f64)  # (F_x, F_y, F_T) on the slot's owner, dyn
    fb.dense(ti.i, spec.nb_capacity).place(pair_f)
    fields = [pair_f]
    pair_p = None
    if spec.track_dissipation:
        pair_p = ti.Vector.field(2, ti.f64)  # dissipation of the pair, erg/s
        fb.dense(ti.i, spec.nb_capacity).place(pair_p)
        fields.append(pair_p)
    pair_forces = _make_pair_forces(spec, st, f, pair_f, pair_p)
    gather = _make_gather(spec, st, f, end, tr, pair_f, pair_p)
    n, active = spec.n, end.active

    @ti.kernel
    def step_kernel(omega: ti.f64, step: ti.i64, then_predict: ti.i32):
        active[None] = 1 if st.fault[None] == 0 else 0
        for i in range(n):
            if active[None] == 1:
                pair_forces(i, step)
        gather(omega, step, then_predict)

    return step_kernel, fields


def _make_pair_forces(spec: Spec, st: State, f: StepParts, pair_f, pair_p) -> Callable:
    pos, velocity = f.access.pos, f.integrator.velocity
    listed_pair, pair_kinematics = f.forces.listed_pair, f.forces.pair_kinematics
    law, onset, flag_overlap = f.contact.law, f.contact.onset, f.access.flag_overlap
    pair_index = f.contact.pair_index
    radius, mass = st.radius, st.mass
    crossings, clamp = spec.crossing_correction, spec.clamp_normal
    track, history = spec.track_dissipation, f.contact.history > 0

    @ti.func
    def pair_forces(i, step):
        """Grain i's listed pairs: each force (on i) and dissipation stored in its slot."""
        xi, xpi, vi, ri, mi = pos(i), st.x_prev[i], velocity(i), radius[i], mass[i]
        for s in range(st.nb_start[i], st.nb_start[i + 1]):
            j, d, dist2, rsum, touching = listed_pair(xi, ri, s)
            crossed = False
            if ti.static(crossings):
                now = ti.cast(1 if touching else 0, ti.i8)
                crossed = st.nb_touch[s] != now
                if crossed:  # slot s is grain i's: no other thread writes it
                    st.nb_touch[s] = now
            fx, fy, ft, pn, pt = 0.0, 0.0, 0.0, 0.0, 0.0
            if touching or crossed:
                nrm, t, overlap, vn, gt, meff, rj = pair_kinematics(xi, vi, ri, mi, j, d, dist2)
                fn = 0.0
                pk = pair_index(i, j)
                if touching:
                    if ti.static(history):
                        fn, ft, pn, pt, shear = law(overlap, vn, gt, meff, ri * rj / (ri + rj),
                                                    st.nb_hist[s].dot(t), pk)
                        st.nb_hist[s] = shear * t  # slot s is grain i's: no other thread's
                    else:
                        fn, ft, pn, pt = law(overlap, vn, gt, meff, pk)
                    flag_overlap(step, i, overlap, ti.min(ri, rj), True)
                if ti.static(crossings):
                    if crossed or ti.static(clamp):  # else onset() is zero
                        dp = xpi - st.x_prev[j]
                        dfn, dpn, dft, dpt = onset(overlap, rsum - ti.sqrt(dp.dot(dp)), touching,
                                                   crossed, vn, gt, meff, pk)
                        fn, pn, ft, pt = fn + dfn, pn + dpn, ft + dft, pt + dpt
                fv = fn * nrm + ft * t
                fx, fy = fv[0], fv[1]
            if ti.static(history):
                if not touching:
                    h = st.nb_hist[s]
                    if h[0] != 0.0 or h[1] != 0.0:
                        st.nb_hist[s] = ti.Vector([0.0, 0.0])
            pair_f[s] = ti.Vector([fx, fy, ft])
            if ti.static(track):
                pair_p[s] = ti.Vector([pn, pt])

    return pair_forces


def _make_gather(spec: Spec, st: State, f: StepParts, end: StepEnd, tr: TransposedList,
                 pair_f, pair_p) -> Callable:
    n = spec.n
    pos, velocity, walls_of = f.access.pos, f.integrator.velocity, f.boundaries.walls_of
    correct_grain, finish, max_of_blocks = end.correct_grain, end.finish, end.max_of_blocks
    part, active, nblocks = end.part, end.active, end.nblocks
    radius = st.radius
    track = spec.track_dissipation
    t_start, t_list = tr.start, tr.slots

    @ti.func
    def gather(omega, step, then_predict):
        """Every grain's force from the slots (parallel over blocks), its correction, and the
        blocks' sums added in block order (serially)."""
        for b in range(nblocks):
            if active[None] == 1:
                torque, power_n, power_t, dmax = 0.0, 0.0, 0.0, 0.0
                for i in range(b * BLOCK, ti.min((b + 1) * BLOCK, n)):
                    ri = radius[i]
                    fi = ti.Vector([0.0, 0.0, 0.0])
                    for s in range(st.nb_start[i], st.nb_start[i + 1]):
                        p = pair_f[s]
                        fi += ti.Vector([p[0], p[1], -ri * p[2]])
                        if ti.static(track):
                            power_n += pair_p[s][0]
                            power_t += pair_p[s][1]
                    for k in range(t_start[i], t_start[i + 1]):
                        p = pair_f[t_list[k]]
                        fi += ti.Vector([-p[0], -p[1], -ri * p[2]])
                    fi, torque_i, pn_i, pt_i = walls_of(i, step, omega, pos(i), st.x_prev[i],
                                                        velocity(i), ri, fi, False, True)
                    st.force[i] = fi
                    torque += torque_i
                    if ti.static(track):
                        power_n += pn_i
                        power_t += pt_i
                    dmax = ti.max(dmax, correct_grain(i, then_predict))
                part[b] = ti.Vector([torque, power_n, power_t, dmax])
        ti.loop_config(serialize=True)
        for _ in range(1):
            if active[None] == 1:
                torque, power_n, power_t = 0.0, 0.0, 0.0
                for b in range(nblocks):
                    torque += part[b][0]
                    power_n += part[b][1]
                    power_t += part[b][2]
                finish(step, omega, torque, power_n, power_t, max_of_blocks())

    return gather
