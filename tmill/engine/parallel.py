"""The parallel step: the same physics as kernels.py, for large N and for GPUs.

Per step: if some grain moved more than 0.45 × skin since the last build, the parallel build of
the Verlet list and its transpose (parallel_build.py, slot for slot the serial build's result);
then one kernel launch, three tasks in a fixed order:

1. (parallel over grains) every listed pair's force, written to its list slot: no two threads
   write the same memory, so nothing is summed in a thread-dependent order;
2. (parallel over blocks of grains) each grain gathers its force in a fixed order — its own
   slots, then the slots that list it as the partner (the transposed list, ascending), then the
   drum and the walls — and is corrected and predicted at once; each block sums its drum torque
   and dissipation in grain order;
3. (serial) the block sums are added in block order to the run's accumulators.

So the result is bitwise the same for any number of threads (no float atomics: the largest
displacement is a per-block maximum too; the build's integer atomics are sorted away, and the
fault record takes the lowest faulting slot). It is not
bitwise the serial path's (the force sums run in another order), and costs more work per step
(every pair force is stored and read back, and a launch per step): it wins only where the threads
outweigh that (docs/model.md has the figures).
Frames (``measure``) and the start-up (``initialise``) use the serial kernels.
"""

# No "from __future__ import annotations": Taichi reads kernel annotations as objects.

import taichi as ti

from tmill.engine.kernels import Kernels
from tmill.engine.parallel_build import TransposedList, make_parallel_build
from tmill.engine.spec import Spec
from tmill.engine.state import FAULT_NAN, FAULT_OVERLAP, State, fields_nbytes

#: Grains per block of task 2 (the unit of the torque and dissipation partial sums). Small enough
#: that a CPU's threads each get many blocks (Taichi hands out a parallel loop's iterations in
#: chunks: at 256, 12 800 grains made 50 blocks and ran on one thread), large enough that the
#: serial sum over blocks stays negligible.
BLOCK = 64


class ParallelKernels:
    """Entry points as :class:`~tmill.engine.kernels.Kernels`: ``advance``, ``measure``,
    ``rebuild``, ``initialise``."""

    def __init__(self, spec: Spec, st: State, serial: Kernels) -> None:
        f = serial.funcs
        pos, velocity, predict, correct = f["pos"], f["velocity"], f["predict"], f["correct"]
        acceleration_of, displacement2 = f["acceleration_of"], f["displacement2"]
        pair_kinematics, law, flag_overlap = f["pair_kinematics"], f["law"], f["flag_overlap"]
        listed_pair, blown_up = f["listed_pair"], f["blown_up"]
        onset, walls_of, record_fault = f["onset"], f["walls_of"], f["record_fault"]
        n, dt = spec.n, spec.dt
        radius, mass = st.radius, st.mass
        crossings, clamp = spec.crossing_correction, spec.clamp_normal
        track = spec.track_dissipation
        rebuild_d2 = (0.45 * spec.skin) ** 2
        nblocks = (n + BLOCK - 1) // BLOCK

        fb = ti.FieldsBuilder()
        pair_f = ti.Vector.field(3, ti.f64)  # (F_x, F_y, F_T) on the slot's owner, dyn
        pair_p = ti.Vector.field(2, ti.f64) if track else None  # dissipation of the pair, erg/s
        # Per block: drum torque, P_n, P_t and the largest squared displacement since the
        # list build (a per-block maximum, not a float atomic on one address: the two cores
        # would pass that cache line back and forth for every grain).
        part = ti.Vector.field(4, ti.f64)
        maxd2, active = ti.field(ti.f64), ti.field(ti.i32)
        # Scalars first, as in State (state.py: the field layout); capacity arrays last.
        fb.place(maxd2, active)
        fb.dense(ti.i, nblocks).place(part)
        tr = TransposedList(fb, spec)
        t_start, t_list = tr.start, tr.slots
        build, scratch = make_parallel_build(spec, st, f, tr, fb)
        fb.dense(ti.i, spec.nb_capacity).place(pair_f)
        if track:
            fb.dense(ti.i, spec.nb_capacity).place(pair_p)
        self._fields = [pair_f, pair_p, part, maxd2, active, tr.start, tr.count, tr.slots,
                        *scratch]
        self._tree = fb.finalize()

        @ti.kernel
        def rebuild_kernel(may_sort: ti.i32):
            build(may_sort)

        @ti.func
        def max_of_blocks():
            """The largest squared displacement over the blocks' maxima (call serially)."""
            m = 0.0
            for b in range(nblocks):
                m = ti.max(m, part[b][3])
            return m

        @ti.kernel
        def predict_kernel():
            for b in range(nblocks):
                m = 0.0
                for i in range(b * BLOCK, ti.min((b + 1) * BLOCK, n)):
                    predict(i)
                    m = ti.max(m, displacement2(i))
                part[b][3] = m
            ti.loop_config(serialize=True)
            for _ in range(1):
                maxd2[None] = max_of_blocks()

        @ti.kernel
        def step_kernel(omega: ti.f64, step: ti.i64, then_predict: ti.i32):
            active[None] = 1 if st.fault[None] == 0 else 0
            for i in range(n):
                if active[None] == 1:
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
                            nrm, t, overlap, vn, gt, meff, rj = pair_kinematics(xi, vi, ri, mi,
                                                                                j, d, dist2)
                            fn = 0.0
                            if touching:
                                fn, ft, pn, pt = law(overlap, vn, gt, meff)
                                flag_overlap(step, i, overlap, ti.min(ri, rj), True)
                            if ti.static(crossings):
                                if crossed or ti.static(clamp):  # else onset() is zero
                                    dp = xpi - st.x_prev[j]
                                    dfn, dpn = onset(overlap, rsum - ti.sqrt(dp.dot(dp)),
                                                     touching, crossed, vn, meff)
                                    fn, pn = fn + dfn, pn + dpn
                            fv = fn * nrm + ft * t
                            fx, fy = fv[0], fv[1]
                        pair_f[s] = ti.Vector([fx, fy, ft])
                        if ti.static(track):
                            pair_p[s] = ti.Vector([pn, pt])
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
                        fi, torque_i, pn_i, pt_i = walls_of(i, step, omega, pos(i),
                                                            st.x_prev[i], velocity(i), ri, fi,
                                                            False, True)
                        torque += torque_i
                        if ti.static(track):
                            power_n += pn_i
                            power_t += pt_i
                        if ti.static(crossings):
                            st.x_prev[i] = pos(i)
                        correct(i, acceleration_of(i, fi))
                        if blown_up(i):
                            ti.atomic_min(st.nan_first[None], i)
                        if then_predict == 1:
                            predict(i)
                            dmax = ti.max(dmax, displacement2(i))
                    part[b] = ti.Vector([torque, power_n, power_t, dmax])
            ti.loop_config(serialize=True)
            for _ in range(1):
                if active[None] == 1:
                    # The serial step's fault record: overlaps (found while computing forces)
                    # before NaNs (after the corrector), each at its lowest slot.
                    g, k = st.overlap_first[None], st.nan_first[None]
                    if g < n:
                        record_fault(FAULT_OVERLAP, step, g, st.grain_fault[g])
                    elif k < n:
                        record_fault(FAULT_NAN, step, k, 0.0)
                    torque, power_n, power_t = 0.0, 0.0, 0.0
                    for b in range(nblocks):
                        torque += part[b][0]
                        power_n += part[b][1]
                        power_t += part[b][2]
                    maxd2[None] = max_of_blocks()
                    st.torque_sum[None] += torque
                    st.torque_steps[None] += 1
                    st.work[None] += torque * omega * dt
                    if ti.static(track):
                        st.diss_n[None] += power_n * dt
                        st.diss_t[None] += power_t * dt
                    st.steps_done[None] += 1

        def advance(nsteps: int, omega: float, step0: int) -> int:
            """``nsteps`` steps from ``step0`` at drum speed ``omega`` (rad/s), one launch per
            step (two when the list is rebuilt); returns the steps done (fewer after a fault)."""
            st.steps_done[None] = 0
            predict_kernel()
            for s in range(nsteps):
                if maxd2[None] > rebuild_d2:
                    if st.fault[None] != 0:
                        break  # a rebuild would re-sort the slots the fault record names
                    rebuild_kernel(1)
                step_kernel(omega, step0 + s, 1 if s < nsteps - 1 else 0)
            return int(st.steps_done[None])

        self.advance = advance
        self.measure = serial.measure
        self.rebuild = lambda keep_slots=False: rebuild_kernel(0 if keep_slots else 1)
        self.initialise = serial.initialise

    def nbytes(self) -> int:
        """Bytes of the fields the parallel step adds to the State's."""
        return fields_nbytes(self._fields)

    def destroy(self) -> None:
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None
