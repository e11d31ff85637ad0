"""The fused kernels of one simulation, specialised with ``ti.static`` on what its scene uses.

One step, in this fixed order: predict every grain → if some grain moved more than 0.45 × skin
since the last build, rebuild the Verlet list at the predicted positions → forces (grain pairs,
drum, straight walls, gravity), with the crossing correction for contacts that started or ended
since the previous force evaluation (contact.py; ``x_prev`` holds the positions of that evaluation)
→ correct every grain → guards (NaN; overlaps are checked where they are computed). Inside one call
the corrector of a step and the predictor of the next run in one pass over the grains. ``advance``
runs K such steps in one serial kernel call: at N ≲ 10⁴ on a CPU the ~20 µs launch cost of a kernel
would otherwise dominate, and a serial loop makes the force summation order, hence the result,
bitwise reproducible. Large N and GPUs take the parallel step instead (parallel.py), built from
the Taichi functions exported in ``Kernels.funcs``; its frames and start-up still use the serial
``measure`` and ``run`` here.

Frame quantities (pressure, contact list) come from ``measure``, which evaluates the same force
routine at the current state without touching the integration state, so recording frames does
not change the trajectory.
"""

# No "from __future__ import annotations": Taichi reads kernel annotations as objects.

import taichi as ti

from tmill.engine.contact import make_crossing_correction, make_pair_law
from tmill.engine.integrators import make_integrator
from tmill.engine.neighbours import make_neighbours
from tmill.engine.spec import Spec
from tmill.engine.state import FAULT_LIST, FAULT_NAN, FAULT_OVERLAP, State
from tmill.frame import DRUM, WALL_BASE


class Kernels:
    """Compiled entry points: ``advance(K, Ω, step0) -> steps done``, ``measure(Ω, step)``,
    ``rebuild(keep_slots=False)``, ``initialise(Ω)`` (the first, third and fourth share one
    kernel) and ``read_contacts(m, i, j, F_N, F_T)`` (the records ``measure`` wrote)."""

    def __init__(self, spec: Spec, st: State) -> None:
        n = spec.n
        dt = spec.dt
        law = make_pair_law(spec)
        onset = make_crossing_correction(spec, law)
        crossings = spec.crossing_correction
        clamp_kinks = crossings and spec.clamp_normal
        predict, correct, velocity, predicted = make_integrator(spec, st)
        cell_of, rebuild, displacement2, build_parts = make_neighbours(spec, st)
        touched = build_parts["touched"]
        q, radius, mass = st.q, st.radius, st.mass
        guard = spec.guard_overlap
        rebuild_d2 = spec.rebuild_d2
        valid_d2 = (0.5 * spec.skin) ** 2
        tangential, gravity = spec.tangential, spec.gravity
        has_drum, drum_r = spec.has_drum, spec.drum_radius
        walls = spec.walls
        track = spec.track_dissipation
        tiny = 1e-12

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
            faulting slot; parallel.py turns them into the record the serial step writes."""
            if overlap > guard * rmin:
                if ti.static(par):
                    if st.grain_fault[i] == 0.0:
                        st.grain_fault[i] = overlap / rmin
                    ti.atomic_min(st.overlap_first[None], i)
                else:
                    record_fault(FAULT_OVERLAP, step, i, overlap / rmin)

        @ti.func
        def record(i, j, fn, ft):
            k = st.n_contacts[None]
            st.c_i[k] = i
            st.c_j[k] = j
            st.c_fn[k] = fn
            st.c_ft[k] = ft
            st.n_contacts[None] = k + 1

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
            if dist > tiny * rsum:
                nrm = d * (1.0 / dist)
            vj = velocity(j)
            mj = mass[j]
            dv = ti.Vector([vi[0] - vj[0], vi[1] - vj[1]])
            t = ti.Vector([-nrm[1], nrm[0]])
            gt = 0.0
            if ti.static(tangential):
                gt = dv.dot(t) - (ri * vi[2] + rj * vj[2])
            return nrm, t, rsum - dist, dv.dot(nrm), gt, mi * mj / (mi + mj), rj

        @ti.func
        def wall_contact(i, step, xi, xi_prev, ri, vi, nrm, wall_v, code, rec: ti.template(),
                         par: ti.template()):
            """Grain i against a wall with inward normal ``nrm``, surface velocity ``wall_v``:
            overlap ``xi`` now and ``xi_prev`` at the previous force evaluation (cm). Returns
            the force and torque on i (F_x, F_y, τ; dyn, dyn cm), F_T, P_n and P_t."""
            meff = mass[i]
            dv = ti.Vector([vi[0], vi[1]]) - wall_v
            vn = dv.dot(nrm)
            t = ti.Vector([-nrm[1], nrm[0]])
            gt = 0.0
            if ti.static(tangential):
                gt = dv.dot(t) - ri * vi[2]
            fn, ft, pn, pt = 0.0, 0.0, 0.0, 0.0
            touching = xi > 0.0
            if touching:
                fn, ft, pn, pt = law(xi, vn, gt, meff)
                flag_overlap(step, i, xi, ri, par)
                if ti.static(rec):
                    st.pressure[i] += fn
                    record(i, code, fn, ft)
            if ti.static(crossings and not rec):
                dfn, dpn = onset(xi, xi_prev, touching, touching != (xi_prev > 0.0), vn, meff)
                fn, pn = fn + dfn, pn + dpn
            f = fn * nrm + ft * t
            return ti.Vector([f[0], f[1], -ri * ft]), ft, pn, pt

        @ti.func
        def drum_of(i, step, omega, xi, vi, ri, fi, rec: ti.template(), par: ti.template()):
            """Grain i (at ``xi``, velocity ``vi``, radius ``ri``; as in ``walls_of``) against
            the drum: its force added to ``fi``; returns ``fi``, the drum torque on the grain
            (dyn cm) and the dissipation rates (erg/s)."""
            torque = 0.0
            power_n = 0.0
            power_t = 0.0
            r2 = xi.dot(xi)
            reach2 = (drum_r - ri) ** 2
            touching = r2 > reach2
            was = touching
            xp = xi
            if ti.static(crossings and not rec):
                xp = st.x_prev[i]
                was = xp.dot(xp) > reach2
            # Only grains touching the wall (now or at the last evaluation) pay for the square
            # root.
            if touching or was:
                r = ti.sqrt(r2)
                overlap = ri + r - drum_r
                overlap_prev = overlap
                if touching != was or ti.static(clamp_kinks):
                    overlap_prev = ri + ti.sqrt(xp.dot(xp)) - drum_r
                nrm = ti.Vector([0.0, 1.0])
                if r > tiny * drum_r:
                    nrm = -xi / r
                p = -drum_r * nrm  # contact point on the wall
                wall_v = omega * ti.Vector([-p[1], p[0]])
                fw, ft, pn, pt = wall_contact(i, step, overlap, overlap_prev, ri, vi, nrm, wall_v,
                                              DRUM, rec, par)
                fi += fw
                torque += -drum_r * ft
                if ti.static(track):
                    power_n += pn
                    power_t += pt
            return fi, torque, power_n, power_t

        @ti.func
        def walls_of(i, step, omega, xi, xpi, vi, ri, fi, rec: ti.template(),
                     par: ti.template()):
            """Grain i (position ``xi`` now and ``xpi`` at the last evaluation, cm; velocity
            ``vi`` = (v_x, v_y, ω) per step; radius ``ri``, cm) against the drum and the straight
            walls: their forces added to ``fi`` one by one (drum first); returns ``fi``, the
            drum torque on the grain (dyn cm) and the dissipation rates (erg/s). ``rec``: a
            frame (pressures, contact list); ``par``: see ``flag_overlap``."""
            torque = 0.0
            power_n = 0.0
            power_t = 0.0
            if ti.static(has_drum):
                # Grains far from the drum until the next list build skip its test
                # (neighbours.py: near_drum).
                if st.near_drum[i] != 0:
                    fi, torque, power_n, power_t = drum_of(i, step, omega, xi, vi, ri, fi, rec,
                                                           par)
            for w in ti.static(range(len(walls))):
                px, py, nx, ny = ti.static(walls[w])
                nrm = ti.Vector([nx, ny])
                overlap = ri - (xi - ti.Vector([px, py])).dot(nrm)
                overlap_prev = overlap
                if ti.static(crossings and not rec):
                    overlap_prev = ri - (xpi - ti.Vector([px, py])).dot(nrm)
                if overlap > 0.0 or overlap_prev > 0.0:
                    fw, _ft, pn, pt = wall_contact(i, step, overlap, overlap_prev, ri, vi, nrm,
                                                   ti.Vector([0.0, 0.0]), WALL_BASE - w, rec,
                                                   par)
                    fi += fw
                    if ti.static(track):
                        power_n += pn
                        power_t += pt
            return fi, torque, power_n, power_t

        @ti.func
        def grain_forces(i, step, omega, n_cross, rec: ti.template(), par: ti.template()):
            """Grain i's listed pairs and walls at the current q, with ``rec`` for a frame
            (pressures, contact list), else for a step (the list's touch flags kept up to
            date; pairs whose overlap changed sign appended to the crossing list, which holds
            ``n_cross`` pairs so far). The pairs' reactions are added to the partners'
            st.force; grain i's own force starts from st.force[i] (what earlier grains' lists
            added) and is returned — it stays in registers — with the drum torque on i
            (dyn cm), the dissipation rates (erg/s; zero unless the ledger is tracked) and
            the new ``n_cross``. ``par``: see ``flag_overlap``."""
            xi = pos(i)
            xpi = xi
            if ti.static(crossings and not rec and (clamp_kinks or len(walls) > 0)):
                xpi = st.x_prev[i]  # (the drum reads it only for grains near it)
            vi = velocity(i)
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
                    nrm, t, overlap, vn, gt, meff, rj = pair_kinematics(xi, vi, ri, mi, j, d,
                                                                        dist2)
                    fn, ft, pn, pt = law(overlap, vn, gt, meff)
                    flag_overlap(step, i, overlap, ti.min(ri, rj), par)
                    if ti.static(rec):
                        pi += fn
                        st.pressure[j] += fn
                        # F_N and F_T are symmetric under i ↔ j (n and t both flip), so
                        # the pair is stored as (min, max) as the file format promises.
                        record(ti.min(i, j), ti.max(i, j), fn, ft)
                    if ti.static(clamp_kinks and not rec):
                        dp = xpi - st.x_prev[j]
                        dp2 = dp.dot(dp)
                        if dp2 < rsum * rsum:  # touching before too (else: an onset)
                            dfn, _dpn = onset(overlap, rsum - ti.sqrt(dp2), True, False, vn,
                                              meff)
                            fn += dfn
                    f = fn * nrm + ft * t
                    fi += ti.Vector([f[0], f[1], -ri * ft])
                    # A plain load and store, not +=: in a parallel loop (the "strips" step) a
                    # field's += compiles to a compare-and-swap atomic per component.
                    st.force[j] = st.force[j] + ti.Vector([-f[0], -f[1], -rj * ft])
                    if ti.static(track):
                        power_n += pn
                        power_t += pt
                if ti.static(crossings and not rec):
                    now = ti.cast(1 if touching else 0, ti.i8)
                    if st.nb_touch[s] != now:
                        st.nb_touch[s] = now
                        st.cross_i[n_cross] = i
                        st.cross_j[n_cross] = j
                        n_cross += 1
            if ti.static(rec):
                st.pressure[i] = pi
            fi, torque, pn_w, pt_w = walls_of(i, step, omega, xi, xpi, vi, ri, fi, rec, par)
            return fi, torque, power_n + pn_w, power_t + pt_w, n_cross

        @ti.func
        def crossing(k):
            """The crossing correction of entry k of the crossing list (a pair whose overlap
            changed sign since the previous force evaluation), added to both grains' st.force;
            returns its dissipation rate (erg/s)."""
            i, j = st.cross_i[k], st.cross_j[k]
            xi, vi, ri = pos(i), velocity(i), radius[i]
            d = xi - pos(j)
            dist2 = d.dot(d)
            rsum = ri + radius[j]
            nrm, _t, overlap, vn, _gt, meff, _rj = pair_kinematics(xi, vi, ri, mass[i], j, d,
                                                                   dist2)
            dp = st.x_prev[i] - st.x_prev[j]
            overlap_prev = rsum - ti.sqrt(dp.dot(dp))
            fn, pn = onset(overlap, overlap_prev, dist2 < rsum * rsum, True, vn, meff)
            f = fn * nrm  # normal only: no torque
            # Plain loads and stores, as in grain_forces (the strips step calls this in a
            # parallel loop, where += would be an atomic).
            st.force[i] = st.force[i] + ti.Vector([f[0], f[1], 0.0])
            st.force[j] = st.force[j] + ti.Vector([-f[0], -f[1], 0.0])
            return pn

        @ti.func
        def clear_forces(rec: ti.template()):
            for i in range(n):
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
            for i in range(n):
                fi, torque_i, pn_i, pt_i, n_cross = grain_forces(i, step, omega, n_cross, rec,
                                                                 False)
                st.force[i] = fi
                torque += torque_i
                if ti.static(track):
                    power_n += pn_i
                    power_t += pt_i
            if ti.static(crossings and not rec):
                # The pairs that crossed, in the order found: few per step, kept out of the
                # loop above so its hot path stays as small as without the correction.
                for k in range(n_cross):
                    pn = crossing(k)
                    if ti.static(track):
                        power_n += pn
            return torque, power_n, power_t

        @ti.func
        def acceleration_of(i, f):
            """(a_x, a_y, α) of grain i under force and torque ``f``, gravity included."""
            a = ti.Vector([f[0] * st.inv_mass[i], f[1] * st.inv_mass[i],
                           f[2] * st.inv_inertia[i]])
            if ti.static(gravity != 0.0):
                a[1] -= gravity
            return a

        @ti.func
        def acceleration(i):
            return acceleration_of(i, st.force[i])

        @ti.func
        def moved2(p, i):
            """Squared distance (cm²) from grain i's list-build position to ``p`` = (x, y, φ),
            its predicted position; not finite (NaN or ∞) when the grain has blown up. This
            is the one blow-up test of the serial and the parallel step: a NaN or infinity
            anywhere in a grain's Nordsieck values (x, y or φ, any order) reaches its
            predicted (x, y, φ), and the test is one comparison on the distance the list
            criterion needs anyway (a separate NaN/Inf test of x and v cost 2.5 % of a step at
            N = 800)."""
            d = ti.Vector([p[0], p[1]]) - st.x_ref[i]
            # + 0 φ: the same number unless φ is NaN or ±∞ (then NaN).
            return d.dot(d) + 0.0 * p[2]

        @ti.func
        def correct_and_test(i, a, then_predict):
            """Correct grain i under acceleration ``a``, predict its next step if
            ``then_predict``, and return ``moved2`` of the (would-be) predicted position:
            bitwise the same whether or not the prediction is stored."""
            correct(i, a)
            d2 = 0.0
            if then_predict:
                predict(i)
                d2 = moved2(q[0, i], i)
            else:
                d2 = moved2(predicted(i), i)
            return d2

        @ti.func
        def predict_all():
            maxd2 = 0.0
            for i in range(n):
                predict(i)
                maxd2 = ti.max(maxd2, displacement2(i))
            return maxd2

        @ti.func
        def correct_all(step, then_predict):
            """Correct every grain; with ``then_predict`` also predict its next step while its
            state is in registers (one pass over memory instead of two; same arithmetic, so
            bitwise the same as separate loops). Returns the largest squared displacement
            since the last list build (of the predicted positions). ``then_predict`` is a
            run-time flag (one well-predicted branch per grain): a template would compile
            the loop twice, and compiling — even from Taichi's cache — is start-up time.
            (Correcting each grain inside the force loop, once its own list is done, was
            13 % slower at N = 800.)"""
            maxd2 = 0.0
            for i in range(n):
                if ti.static(crossings):
                    st.x_prev[i] = pos(i)  # where this step's forces were evaluated
                d2 = correct_and_test(i, acceleration(i), then_predict)
                if not d2 < ti.math.inf:
                    record_fault(FAULT_NAN, step, i, 0.0)
                maxd2 = ti.max(maxd2, d2)
            return maxd2

        @ti.kernel
        def run(mode: ti.i32, nsteps: ti.i32, omega: ti.f64, step0: ti.i64) -> ti.i32:
            """mode 0: ``nsteps`` steps numbered from ``step0`` at drum speed ``omega`` (rad/s);
            1: start the scheme with the true initial accelerations in q₂ (higher orders zero);
            2: build the list; 3: build it keeping the slot order (no spatial sort). Returns
            the steps done (fewer than ``nsteps`` after a fault). One kernel for all, so the
            force routine is compiled (and loaded from Taichi's cache) once."""
            ti.loop_config(serialize=True)
            for _ in range(1):
                st.steps_done[None] = 0
                maxd2 = 0.0
                if mode == 0:
                    maxd2 = predict_all()
                elif mode == 1:
                    for i in range(n):
                        st.x_prev[i] = pos(i)
                    if ti.static(crossings):  # the list's flags follow x_prev
                        for i in range(n):
                            for s in range(st.nb_start[i], st.nb_start[i + 1]):
                                st.nb_touch[s] = touched(i, st.nb_list[s])
                else:
                    maxd2 = 2.0 * rebuild_d2 + 1.0
                for s in range(nsteps if mode == 0 else 1):
                    if st.fault[None] == 0 or mode >= 2:
                        step = step0 + s
                        if maxd2 > rebuild_d2:
                            rebuild(mode != 3)
                        if mode <= 1:
                            torque, power_n, power_t = forces(step, omega, False)
                            if mode == 1:
                                for i in range(n):
                                    q[2, i] = 0.5 * dt * dt * acceleration(i)
                            else:
                                st.torque_sum[None] += torque
                                st.torque_steps[None] += 1
                                st.work[None] += torque * omega * dt
                                if ti.static(track):
                                    st.diss_n[None] += power_n * dt
                                    st.diss_t[None] += power_t * dt
                                maxd2 = correct_all(step, s < nsteps - 1)
                                st.steps_done[None] += 1
            return st.steps_done[None]

        @ti.kernel
        def measure(omega: ti.f64, step: ti.i64):
            ti.loop_config(serialize=True)
            for _ in range(1):
                for i in range(n):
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

        self.advance = lambda nsteps, omega, step0: run(0, nsteps, omega, step0)
        self.read_contacts = read_contacts
        self.initialise = lambda omega: run(1, 0, omega, 0)
        self.rebuild = lambda keep_slots=False: run(3 if keep_slots else 2, 0, 0.0, 0)
        self.measure = measure
        # Building blocks for the parallel step (parallel.py).
        self.funcs = dict(
            pos=pos, velocity=velocity, predict=predict, correct=correct,
            acceleration_of=acceleration_of, displacement2=displacement2,
            cell_of=cell_of, **build_parts,
            listed_pair=listed_pair, pair_kinematics=pair_kinematics, onset=onset,
            flag_overlap=flag_overlap, law=law, correct_and_test=correct_and_test,
            walls_of=walls_of, record_fault=record_fault, grain_forces=grain_forces,
            crossing=crossing,
        )
