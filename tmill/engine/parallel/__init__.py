"""The parallel step: the same physics as kernels.py, for large N and for GPUs.

Per step: if some grain moved more than 0.45 × skin since the last build, the parallel build of
the Verlet list (parallel_build.py, slot for slot the serial build's result); then the step. Two
schemes compute the forces:

- **strips** (CPU threads, ``spec.parallel == "strips"``). At every build the grid's cell
  columns are cut into :data:`STRIPS` strips of about equal grain counts. The half list pairs a
  grain only with grains of its own cell column or the next, so a strip's pairs touch grains
  of that strip and the next: the even strips run in parallel, then the odd ones, each strip
  serially over its grains with the serial step's own routine (``grain_forces``: a pair's force
  computed once and added to both grains), its crossing corrections at its end. Odd strip s
  then completes the forces of strips s and s + 1, which no other thread touches in that
  phase, so it corrects and predicts their grains while they are in its cache. Threads take
  the strips of a phase from an integer counter (dynamic load balance) and wait on counters
  of strips done between the phases and the steps, so one launch — one parallel task, one
  wake-up of the threads — runs all the steps up to the next list build; a strip's sums do not
  depend on which thread computed it.
- **pairs** (GPUs, ``"pairs"``). Every listed pair's force is written to its list slot (parallel
  over grains); each grain then gathers its force in a fixed order — its own slots, the slots
  that list it as the partner (the transposed list, ascending), the drum, the walls — and is
  corrected and predicted (parallel over blocks of grains). Every pair is visited from both
  grains and its force stored and read back: more work, but parallel over N, not over strips.

At a step's end, the strips' or blocks' sums of drum torque and dissipation are added in a
fixed order to the run's accumulators (by one thread). No float is summed in a
thread-dependent order (the largest displacement is a per-block maximum; the build's integer
atomics are sorted away; the fault record takes the lowest faulting slot), so either scheme is
bitwise the same for any number of threads; neither is bitwise the serial path's (the force
sums run in another order). Frames (``measure``) and the start-up (``initialise``) use the
serial kernels.
"""

# No "from __future__ import annotations": Taichi reads kernel annotations as objects.

import taichi as ti

from tmill.engine.kernels import Kernels, StepParts
from tmill.engine.parallel.build import TransposedList, make_parallel_build
from tmill.engine.spec import Spec
from tmill.engine.state import FAULT_NAN, FAULT_OVERLAP, State, fields_nbytes

#: Grains per block of the predictor and, for "pairs", of the corrector (the unit of the torque
#: and dissipation partial sums): many blocks per GPU, few enough that the serial reduction over
#: blocks stays negligible.
BLOCK = 64
#: Strips of cell columns ("strips" scheme; fewer where the grid has fewer columns). A fixed
#: count, so the summation order — hence the result — does not depend on the thread count;
#: 32 per phase keep the threads of a many-core CPU busy despite uneven strips.
STRIPS = 64
#: The fewest iterations of a CPU parallel loop Taichi 1.7 gives one thread: its
#: make_cpu_multithreaded_range_for pass cuts the loop into one contiguous run per thread, each
#: at least this long, so a loop of fewer iterations runs on one thread. The strip loops run
#: jobs × CHUNK iterations, of which every CHUNK-th takes work.
CHUNK = 512
#: Most steps of one launch of the strips step (it returns earlier when the list needs a build).
STEPS_PER_LAUNCH = 256


class ParallelKernels:
    """Entry points as :class:`~tmill.engine.kernels.Kernels`: ``advance``, ``measure``,
    ``rebuild``, ``initialise``."""

    def __init__(self, spec: Spec, st: State, serial: Kernels) -> None:
        f = serial.parts
        n = spec.n
        strips = spec.parallel == "strips"
        nblocks = (n + BLOCK - 1) // BLOCK
        fb = ti.FieldsBuilder()
        # Per block: drum torque, P_n, P_t (the "pairs" scheme) and the largest squared
        # displacement since the list build (a per-block maximum, not a float atomic on one
        # address: the cores would pass that cache line back and forth for every grain).
        part = ti.Vector.field(4, ti.f64)
        maxd2, active = ti.field(ti.f64), ti.field(ti.i32)
        # Scalars first, as in State (state.py: the field layout); capacity arrays last.
        fb.place(maxd2, active)
        fb.dense(ti.i, nblocks).place(part)
        self._fields = [part, maxd2, active]
        shared = _shared(spec, st, f, part, maxd2, active, nblocks)
        if strips:
            step_kernel, bounds, clear_forces, fields = _strip_scheme(spec, st, f, fb, shared)
            build, scratch = make_parallel_build(spec, st, f, None, fb)
        else:
            tr = TransposedList(fb, spec)
            build, scratch = make_parallel_build(spec, st, f, tr, fb)
            step_kernel, fields = _pair_scheme(spec, st, f, fb, shared, tr)
            bounds = clear_forces = None
            fields += [tr.start, tr.count, tr.slots]
        self._fields += [*fields, *scratch]
        self._tree = fb.finalize()
        predict, displacement2 = f.integrator.predict, f.neighbours.displacement2
        max_of_blocks = shared["max_of_blocks"]
        rebuild_d2 = spec.rebuild_d2

        @ti.kernel
        def rebuild_kernel(may_sort: ti.i32):
            build(may_sort)
            if ti.static(strips):
                bounds()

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

        def advance(nsteps: int, omega: float, step0: int) -> int:
            """``nsteps`` steps from ``step0`` at drum speed ``omega`` (rad/s): "strips" runs
            the steps between two list builds in one launch, "pairs" one launch per step (a
            build is one more); returns the steps done (fewer after a fault)."""
            st.steps_done[None] = 0
            if strips:  # each step leaves the forces zeroed for the next; frames do not
                clear_forces()
            predict_kernel()
            s = 0
            while s < nsteps:
                if maxd2[None] > rebuild_d2:
                    if st.fault[None] != 0:
                        break  # a rebuild would re-sort the slots the fault record names
                    rebuild_kernel(1)
                if strips:
                    s += step_kernel(omega, step0, s, nsteps)
                    if st.fault[None] != 0:
                        break
                else:
                    step_kernel(omega, step0 + s, 1 if s < nsteps - 1 else 0)
                    s += 1
            return int(st.steps_done[None])

        self.advance = advance
        self.measure = serial.measure
        self.read_contacts = serial.read_contacts
        self.rebuild = lambda keep_slots=False: rebuild_kernel(0 if keep_slots else 1)
        self.initialise = serial.initialise

    def nbytes(self) -> int:
        """Bytes of the fields the parallel step adds to the State's."""
        return fields_nbytes(self._fields)

    def destroy(self) -> None:
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None


def _shared(spec: Spec, st: State, f: StepParts, part, maxd2, active, nblocks: int) -> dict:
    """The Taichi functions both schemes use to correct grains and to end a step."""
    n, dt = spec.n, spec.dt
    pos = f.access.pos
    acceleration_of = f.stepping.acceleration_of
    correct_and_test, record_fault = f.stepping.correct_and_test, f.access.record_fault
    crossings, track = spec.crossing_correction, spec.track_dissipation

    @ti.func
    def max_of_blocks():
        """The largest squared displacement over the blocks' maxima (call serially)."""
        m = 0.0
        for b in range(nblocks):
            m = ti.max(m, part[b][3])
        return m

    @ti.func
    def correct_grain(i, then_predict):
        """Correct grain i under st.force[i] (and with ``then_predict`` predict its next
        step); returns ``moved2`` of its predicted position (the largest over all grains asks
        for a list build only after a prediction). A blown-up grain is noted in
        ``nan_first``."""
        if ti.static(crossings):
            st.x_prev[i] = pos(i)  # where this step's forces were evaluated
        d2 = correct_and_test(i, acceleration_of(i, st.force[i]), then_predict == 1)
        if not d2 < ti.math.inf:
            ti.atomic_min(st.nan_first[None], i)
        return d2

    @ti.func
    def finish(step, omega, torque, power_n, power_t, largest_d2):
        """The serial end of a step: the fault record and the accumulators, given the step's
        drum torque (dyn cm) and dissipation rates (erg/s) summed in a fixed order, and the
        largest squared displacement since the list build."""
        # The serial step's fault record: overlaps (found while computing forces) before NaNs
        # (after the corrector), each at its lowest slot.
        g, k = st.overlap_first[None], st.nan_first[None]
        if g < n:
            record_fault(FAULT_OVERLAP, step, g, st.grain_fault[g])
        elif k < n:
            record_fault(FAULT_NAN, step, k, 0.0)
        maxd2[None] = largest_d2
        st.torque_sum[None] += torque
        st.torque_steps[None] += 1
        st.work[None] += torque * omega * dt
        if ti.static(track):
            st.diss_n[None] += power_n * dt
            st.diss_t[None] += power_t * dt
        st.steps_done[None] += 1

    return dict(max_of_blocks=max_of_blocks, correct_grain=correct_grain, finish=finish,
                part=part, active=active, nblocks=nblocks, maxd2=maxd2)


def _strip_scheme(spec: Spec, st: State, f: StepParts, fb: ti.FieldsBuilder, shared: dict):
    """The "strips" step kernel, the ``bounds()`` function the list build ends with, and the
    fields they placed in ``fb``."""
    n, ncx, ncy = spec.n, spec.ncx, spec.ncy
    nstrips = min(STRIPS, ncx)
    grain_forces, crossing = f.forces.grain_forces, f.forces.crossing
    correct_grain, finish = shared["correct_grain"], shared["finish"]
    crossings, track = spec.crossing_correction, spec.track_dissipation
    # Per strip: its first cell column (and the end); its drum torque, P_n, P_t and largest
    # squared displacement; its part of the crossing list: from cross_lo (the list slots of
    # the strips before it, a bound on their crossings) to cross_hi.
    col = ti.field(ti.i32)
    strip_part = ti.Vector.field(4, ti.f64)
    cross_lo, cross_hi = ti.field(ti.i32), ti.field(ti.i32)
    fb.dense(ti.i, nstrips + 1).place(col)
    fb.dense(ti.i, nstrips).place(strip_part, cross_lo, cross_hi)
    # Per step of a launch: even strips taken, even strips done, odd taken, odd done.
    jobs = ti.field(ti.i32)
    fb.dense(ti.ij, (STEPS_PER_LAUNCH, 4)).place(jobs)
    progress, stop = ti.field(ti.i32), ti.field(ti.i32)  # steps done in this launch; last one
    fb.place(progress, stop)
    maxd2 = shared["maxd2"]
    rebuild_d2 = spec.rebuild_d2
    jobs_a, jobs_b = (nstrips + 1) // 2, nstrips // 2 + 1

    @ti.func
    def strip_range(s):
        """The strip's grains: ``cell_grains[lo:hi]`` (a column is a run of cells)."""
        return st.cell_start[col[s] * ncy], st.cell_start[col[s + 1] * ncy]

    @ti.func
    def bounds():
        """Cut the columns into strips of about n / nstrips grains, each at least one column
        wide, and give each strip its part of the crossing list."""
        ti.loop_config(serialize=True)
        for _ in range(1):
            col[0] = 0
            for s in range(1, nstrips):
                g = col[s - 1] + 1
                while g < ncx - (nstrips - s) and st.cell_start[g * ncy] < (s * n) // nstrips:
                    g += 1
                col[s] = g
            col[nstrips] = ncx
        ti.loop_config(serialize=True)  # 64 iterations: one thread anyway (see CHUNK)
        for s in range(nstrips):
            lo, hi = strip_range(s)
            slots = 0
            for k in range(lo, hi):
                i = st.cell_grains[k]
                slots += st.nb_start[i + 1] - st.nb_start[i]
            cross_hi[s] = slots
        ti.loop_config(serialize=True)
        for _ in range(1):
            running = 0
            for s in range(nstrips):
                slots = cross_hi[s]
                cross_lo[s] = running
                running += slots

    @ti.func
    def strip_forces(s, omega, step):
        """The pair and wall forces of strip s's grains, serially in cell order, then the
        crossing corrections of its pairs; its sums go to strip_part[s]."""
        lo, hi = strip_range(s)
        torque, power_n, power_t = 0.0, 0.0, 0.0
        n_cross = cross_lo[s]
        for k in range(lo, hi):
            i = st.cell_grains[k]
            fi, torque_i, pn_i, pt_i, n_cross = grain_forces(i, step, omega, n_cross, False,
                                                             True)
            st.force[i] = fi
            torque += torque_i
            if ti.static(track):
                power_n += pn_i
                power_t += pt_i
        if ti.static(crossings):
            for k in range(cross_lo[s], n_cross):
                pn = crossing(k)
                if ti.static(track):
                    power_n += pn
        strip_part[s] = ti.Vector([torque, power_n, power_t, 0.0])

    @ti.func
    def strip_correct(s, then_predict):
        """Correct strip s's grains (their forces complete); returns their largest squared
        displacement since the list build, and zeroes their forces for the next step."""
        lo, hi = strip_range(s)
        dmax = 0.0
        for k in range(lo, hi):
            i = st.cell_grains[k]
            dmax = ti.max(dmax, correct_grain(i, then_predict))
            st.force[i] = ti.Vector([0.0, 0.0, 0.0])
        return dmax

    @ti.func
    def odd_job(job, omega, step, then_predict):
        s = 2 * job - 1
        if s >= 0:
            strip_forces(s, omega, step)
            strip_part[s][3] = strip_correct(s, then_predict)
        if s + 1 < nstrips:
            strip_part[s + 1][3] = strip_correct(s + 1, then_predict)

    @ti.kernel
    def clear_forces():
        for i in range(n):
            st.force[i] = ti.Vector([0.0, 0.0, 0.0])

    @ti.func
    def end_of_step(omega, step):
        """The strips' sums, added in strip order, and the serial end of the step."""
        torque, power_n, power_t, dmax = 0.0, 0.0, 0.0, 0.0
        for s in range(nstrips):
            p = strip_part[s]
            torque += p[0]
            power_n += p[1]
            power_t += p[2]
            dmax = ti.max(dmax, p[3])
        finish(step, omega, torque, power_n, power_t, dmax)

    @ti.func
    def read(counter: ti.template(), k, c):
        """An atomic read: a plain load in a wait loop could be hoisted out of it."""
        return ti.atomic_add(counter[k, c], 0)

    @ti.kernel
    def steps_kernel(omega: ti.f64, step0: ti.i64, s0: ti.i32, nsteps: ti.i32) -> ti.i32:
        """Steps s0, s0 + 1, … (numbered from ``step0``) of a call of ``nsteps``, until the
        list needs a build, a fault, :data:`STEPS_PER_LAUNCH` steps or the call's end;
        returns the steps done. One parallel task: every parallel task costs a wake-up of
        the worker threads (~0.1–0.2 ms on the 2-core VM)."""
        ti.loop_config(serialize=True)
        for k in range(STEPS_PER_LAUNCH):
            for c in ti.static(range(4)):
                jobs[k, c] = 0
        progress[None] = 0
        stop[None] = 1 if st.fault[None] != 0 else 0
        kmax = ti.min(nsteps - s0, STEPS_PER_LAUNCH)
        # Every CHUNK-th iteration (one per CHUNK a thread is given: see CHUNK) joins the
        # step in progress: it takes even strips from the step's counter, waits until every
        # even strip is done, takes odd strips; the thread finishing the last odd strip ends
        # the step and decides whether the next one runs in this launch. The waits cannot
        # deadlock: they wait only for strips that running threads have taken, and a thread
        # that arrives late finds the work of the steps before it done.
        for h in range(jobs_a * CHUNK):
            if h % CHUNK == 0:
                k = ti.atomic_add(progress[None], 0)
                while k < kmax and ti.atomic_add(stop[None], 0) == 0:
                    s = s0 + k
                    step = step0 + s
                    then_predict = 1 if s < nsteps - 1 else 0
                    job = ti.atomic_add(jobs[k, 0], 1)
                    while job < jobs_a:
                        strip_forces(2 * job, omega, step)
                        ti.atomic_add(jobs[k, 1], 1)
                        job = ti.atomic_add(jobs[k, 0], 1)
                    while read(jobs, k, 1) < jobs_a:
                        pass
                    # A grain's pairs lie in its strip and the next, so odd strip s's forces
                    # complete the grains of s and s + 1, which only its thread touches now:
                    # it corrects them while they are in its cache. Job 0 stands for
                    # "strip −1": it corrects strip 0.
                    job = ti.atomic_add(jobs[k, 2], 1)
                    while job < jobs_b:
                        odd_job(job, omega, step, then_predict)
                        if ti.atomic_add(jobs[k, 3], 1) == jobs_b - 1:
                            end_of_step(omega, step)
                            if st.fault[None] != 0 or maxd2[None] > rebuild_d2:
                                stop[None] = 1
                            ti.atomic_add(progress[None], 1)  # after stop: others read both
                        job = ti.atomic_add(jobs[k, 2], 1)
                    while ti.atomic_add(progress[None], 0) <= k:
                        pass
                    k = ti.atomic_add(progress[None], 0)
        return progress[None]

    return steps_kernel, bounds, clear_forces, [col, strip_part, cross_lo, cross_hi, jobs,
                                                 progress, stop]


def _pair_scheme(spec: Spec, st: State, f: StepParts, fb: ti.FieldsBuilder, shared: dict,
                 tr: TransposedList):
    """The "pairs" step kernel and the fields it placed in ``fb``."""
    n = spec.n
    pos, velocity = f.access.pos, f.integrator.velocity
    pair_kinematics, law, flag_overlap = f.forces.pair_kinematics, f.contact.law, f.access.flag_overlap
    listed_pair, onset, walls_of = f.forces.listed_pair, f.contact.onset, f.boundaries.walls_of
    correct_grain, finish = shared["correct_grain"], shared["finish"]
    max_of_blocks = shared["max_of_blocks"]
    part, active, nblocks = shared["part"], shared["active"], shared["nblocks"]
    radius, mass = st.radius, st.mass
    crossings, clamp = spec.crossing_correction, spec.clamp_normal
    track = spec.track_dissipation
    t_start, t_list = tr.start, tr.slots
    pair_f = ti.Vector.field(3, ti.f64)  # (F_x, F_y, F_T) on the slot's owner, dyn
    fb.dense(ti.i, spec.nb_capacity).place(pair_f)
    fields = [pair_f]
    pair_p = None
    if track:
        pair_p = ti.Vector.field(2, ti.f64)  # dissipation of the pair, erg/s
        fb.dense(ti.i, spec.nb_capacity).place(pair_p)
        fields.append(pair_p)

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
                        nrm, t, overlap, vn, gt, meff, rj = pair_kinematics(xi, vi, ri, mi, j,
                                                                            d, dist2)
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

    return step_kernel, fields
