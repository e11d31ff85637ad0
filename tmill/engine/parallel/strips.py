"""The "strips" parallel step (CPU threads): the grid's cell columns cut into strips; even strips
in parallel, then odd ones, each serially with the serial step's own pair routine; all the
steps up to the next list build in one launch (see the package docstring)."""

# No "from __future__ import annotations": Taichi reads kernel annotations as objects.

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import taichi as ti

from tmill.engine.kernels import StepParts
from tmill.engine.parallel.common import StepEnd
from tmill.engine.spec import Spec
from tmill.engine.state import State, live_count

#: Strips of cell columns (fewer where the grid has fewer columns). A fixed count, so the
#: summation order — hence the result — does not depend on the thread count; 32 per phase keep
#: the threads of a many-core CPU busy despite uneven strips.
STRIPS = 64
#: The fewest iterations of a CPU parallel loop Taichi 1.7 gives one thread: its
#: make_cpu_multithreaded_range_for pass cuts the loop into one contiguous run per thread, each
#: at least this long, so a loop of fewer iterations runs on one thread. The strip loops run
#: jobs × CHUNK iterations, of which every CHUNK-th takes work.
CHUNK = 512
#: Most steps of one launch (it returns earlier when the list needs a build).
STEPS_PER_LAUNCH = 256


@dataclass(frozen=True)
class StripScheme:
    """``step_kernel(omega, step0, s0, nsteps) -> steps done``; ``bounds()`` (the list build
    ends with it); ``clear_forces()`` (a kernel); ``fields`` it placed."""

    step_kernel: Callable
    bounds: Callable
    clear_forces: Callable
    fields: list


@dataclass(frozen=True)
class _StripFields:
    """Per strip: its first cell column (``col``, and the end), its drum torque, P_n, P_t and
    largest squared displacement (``part``), its part of the crossing list from ``cross_lo``
    (the list slots of the strips before it, a bound on their crossings) to ``cross_hi``. Per
    step of a launch (``jobs``): even strips taken, even done, odd taken, odd done.
    ``progress``: steps done in this launch; ``stop``: the last one ran."""

    nstrips: int
    col: Any
    part: Any
    cross_lo: Any
    cross_hi: Any
    jobs: Any
    progress: Any
    stop: Any

    @classmethod
    def place(cls, fb: ti.FieldsBuilder, nstrips: int) -> "_StripFields":
        col = ti.field(ti.i32)
        part = ti.Vector.field(4, ti.f64)
        cross_lo, cross_hi = ti.field(ti.i32), ti.field(ti.i32)
        fb.dense(ti.i, nstrips + 1).place(col)
        fb.dense(ti.i, nstrips).place(part, cross_lo, cross_hi)
        jobs = ti.field(ti.i32)
        fb.dense(ti.ij, (STEPS_PER_LAUNCH, 4)).place(jobs)
        progress, stop = ti.field(ti.i32), ti.field(ti.i32)
        fb.place(progress, stop)
        return cls(nstrips, col, part, cross_lo, cross_hi, jobs, progress, stop)

    def all(self) -> list:
        return [self.col, self.part, self.cross_lo, self.cross_hi, self.jobs, self.progress,
                self.stop]


def make_strip_scheme(spec: Spec, st: State, f: StepParts, fb: ti.FieldsBuilder,
                      end: StepEnd) -> StripScheme:
    sf = _StripFields.place(fb, min(STRIPS, spec.ncx))
    strip_range, bounds = _make_bounds(spec, st, sf)
    strip_forces, odd_job, end_of_step = _make_strip_work(spec, st, f, end, sf, strip_range)
    steps_kernel = _make_steps_kernel(spec, st, end, sf, strip_forces, odd_job, end_of_step)
    live = live_count(spec, st)

    @ti.kernel
    def clear_forces():
        for i in range(live()):
            st.force[i] = ti.Vector([0.0, 0.0, 0.0])

    return StripScheme(step_kernel=steps_kernel, bounds=bounds, clear_forces=clear_forces,
                       fields=sf.all())


def _make_bounds(spec: Spec, st: State, sf: _StripFields) -> tuple[Callable, Callable]:
    ncx, ncy, nstrips = spec.ncx, spec.ncy, sf.nstrips
    col, cross_lo, cross_hi = sf.col, sf.cross_lo, sf.cross_hi
    live = live_count(spec, st)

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
                while g < ncx - (nstrips - s) and st.cell_start[g * ncy] < (s * live()) // nstrips:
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

    return strip_range, bounds


def _make_strip_work(spec: Spec, st: State, f: StepParts, end: StepEnd, sf: _StripFields,
                     strip_range: Callable) -> tuple[Callable, Callable, Callable]:
    nstrips = sf.nstrips
    grain_forces, crossing = f.forces.grain_forces, f.forces.crossing
    correct_grain, finish = end.correct_grain, end.finish
    crossings, track = spec.crossing_correction, spec.track_dissipation
    strip_part, cross_lo = sf.part, sf.cross_lo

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
                pn, pt = crossing(k, step)
                if ti.static(track):
                    power_n += pn
                    power_t += pt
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
        """Odd strip 2·job − 1 (job 0 stands for "strip −1"): its forces complete the grains
        of that strip and the next, which only this thread touches now; correct both."""
        s = 2 * job - 1
        if s >= 0:
            strip_forces(s, omega, step)
            strip_part[s][3] = strip_correct(s, then_predict)
        if s + 1 < nstrips:
            strip_part[s + 1][3] = strip_correct(s + 1, then_predict)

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

    return strip_forces, odd_job, end_of_step


@ti.func
def _read(counter: ti.template(), k, c):
    """An atomic read: a plain load in a wait loop could be hoisted out of it."""
    return ti.atomic_add(counter[k, c], 0)


def _make_steps_kernel(spec: Spec, st: State, end: StepEnd, sf: _StripFields,
                       strip_forces: Callable, odd_job: Callable,
                       end_of_step: Callable) -> Callable:
    nstrips, rebuild_d2, maxd2 = sf.nstrips, spec.rebuild_d2, end.maxd2
    jobs, progress, stop = sf.jobs, sf.progress, sf.stop
    jobs_a, jobs_b = (nstrips + 1) // 2, nstrips // 2 + 1

    @ti.kernel
    def steps_kernel(omega: ti.f64, step0: ti.i64, s0: ti.i32, nsteps: ti.i32) -> ti.i32:
        """Steps s0, s0 + 1, … (numbered from ``step0``) of a call of ``nsteps``, until the
        list needs a build, a fault, :data:`STEPS_PER_LAUNCH` steps or the call's end;
        returns the steps done. One parallel task: every parallel task costs a wake-up of
        the worker threads."""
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
                    while _read(jobs, k, 1) < jobs_a:
                        pass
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

    return steps_kernel
