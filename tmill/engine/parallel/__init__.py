"""The parallel step: the same physics as kernels.py, for large N and for GPUs.

Per step: if some grain moved more than 0.45 × skin since the last build, the parallel build of
the Verlet list (build.py, slot for slot the serial build's result); then the step. Two schemes
compute the forces:

- **strips** (CPU threads, ``spec.parallel == "strips"``, strips.py). At every build the grid's
  cell columns are cut into :data:`STRIPS` strips of about equal grain counts. The half list
  pairs a grain only with grains of its own cell column or the next, so a strip's pairs touch
  grains of that strip and the next: the even strips run in parallel, then the odd ones, each
  strip serially over its grains with the serial step's own routine (``grain_forces``: a pair's
  force computed once and added to both grains), its crossing corrections at its end. Odd strip
  s then completes the forces of strips s and s + 1, which no other thread touches in that
  phase, so it corrects and predicts their grains while they are in its cache. Threads take the
  strips of a phase from an integer counter (dynamic load balance) and wait on counters of
  strips done between the phases and the steps, so one launch — one parallel task, one wake-up
  of the threads — runs all the steps up to the next list build; a strip's sums do not depend on
  which thread computed it.
- **pairs** (GPUs, ``"pairs"``, pairs.py). Every listed pair's force is written to its list slot
  (parallel over grains); each grain then gathers its force in a fixed order — its own slots,
  the slots that list it as the partner (the transposed list, ascending), the drum, the walls —
  and is corrected and predicted (parallel over blocks of grains). Every pair is visited from
  both grains and its force stored and read back: more work, but parallel over N, not over
  strips.

At a step's end, the strips' or blocks' sums of drum torque and dissipation are added in a fixed
order to the run's accumulators (by one thread). No float is summed in a thread-dependent order
(the largest displacement is a per-block maximum; the build's integer atomics are sorted away;
the fault record takes the lowest faulting slot), so either scheme is bitwise the same for any
number of threads; neither is bitwise the serial path's (the force sums run in another order).
Frames (``measure``) and the start-up (``initialise``) use the serial kernels.
"""

# No "from __future__ import annotations": Taichi reads kernel annotations as objects.

import taichi as ti

from tmill.engine.kernels import Kernels
from tmill.engine.parallel.build import TransposedList, make_parallel_build
from tmill.engine.parallel.common import BLOCK, StepEnd, make_step_end
from tmill.engine.parallel.pairs import make_pair_scheme
from tmill.engine.parallel.strips import make_strip_scheme
from tmill.engine.spec import Spec
from tmill.engine.state import State, fields_nbytes, live_count


class ParallelKernels:
    """Entry points as :class:`~tmill.engine.kernels.Kernels`: ``advance``, ``measure``,
    ``rebuild``, ``initialise``."""

    def __init__(self, spec: Spec, st: State, serial: Kernels) -> None:
        f = serial.parts
        fb = ti.FieldsBuilder()
        end = make_step_end(spec, st, f, fb)
        self._fields = [end.part, end.maxd2, end.active]
        self._strips = spec.parallel == "strips"
        if self._strips:
            scheme = make_strip_scheme(spec, st, f, fb, end)
            build, scratch = make_parallel_build(spec, st, f, None, fb)
            self._step, bounds, self._clear = scheme.step_kernel, scheme.bounds, \
                scheme.clear_forces
            fields = scheme.fields
        else:
            tr = TransposedList(fb, spec)
            build, scratch = make_parallel_build(spec, st, f, tr, fb)
            self._step, fields = make_pair_scheme(spec, st, f, fb, end, tr)
            bounds = self._clear = None
            fields += [tr.start, tr.count, tr.slots]
        self._fields += [*fields, *scratch]
        self._tree = fb.finalize()
        self._end = end
        self._rebuild_d2 = spec.rebuild_d2
        self._rebuild_kernel, self._predict_kernel = _make_kernels(spec, st, f, end, build, bounds)
        self._st = st
        self.measure = serial.measure
        self.read_contacts = serial.read_contacts
        self.rebuild = lambda keep_slots=False: self._rebuild_kernel(0 if keep_slots else 1)
        self.initialise = serial.initialise

    def advance(self, nsteps: int, omega: float, step0: int) -> int:
        """``nsteps`` steps from ``step0`` at drum speed ``omega`` (rad/s): "strips" runs the
        steps between two list builds in one launch, "pairs" one launch per step (a build is
        one more); returns the steps done (fewer after a fault)."""
        st, maxd2 = self._st, self._end.maxd2
        st.steps_done[None] = 0
        if self._strips:  # each step leaves the forces zeroed for the next; frames do not
            self._clear()
        self._predict_kernel()
        s = 0
        while s < nsteps:
            if maxd2[None] > self._rebuild_d2:
                if st.fault[None] != 0:
                    break  # a rebuild would re-sort the slots the fault record names
                self._rebuild_kernel(1)
            if self._strips:
                s += self._step(omega, step0, s, nsteps)
                if st.fault[None] != 0:
                    break
            else:
                self._step(omega, step0 + s, 1 if s < nsteps - 1 else 0)
                s += 1
        return int(st.steps_done[None])

    def nbytes(self) -> int:
        """Bytes of the fields the parallel step adds to the State's."""
        return fields_nbytes(self._fields)

    def destroy(self) -> None:
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None


def _make_kernels(spec: Spec, st: State, f, end: StepEnd, build, bounds):
    """The list build (then the strips' bounds) and the predictor sweep, as kernels."""
    nblocks, live = end.nblocks, live_count(spec, st)
    predict, displacement2 = f.integrator.predict, f.neighbours.displacement2
    part, maxd2, max_of_blocks = end.part, end.maxd2, end.max_of_blocks
    strips = bounds is not None

    @ti.kernel
    def rebuild_kernel(may_sort: ti.i32):
        build(may_sort)
        if ti.static(strips):
            bounds()

    @ti.kernel
    def predict_kernel():
        for b in range(nblocks):
            m = 0.0
            for i in range(b * BLOCK, ti.min((b + 1) * BLOCK, live())):
                predict(i)
                m = ti.max(m, displacement2(i))
            part[b][3] = m
        ti.loop_config(serialize=True)
        for _ in range(1):
            maxd2[None] = max_of_blocks()

    return rebuild_kernel, predict_kernel
