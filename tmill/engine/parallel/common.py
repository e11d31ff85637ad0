"""What both parallel schemes share: per-block partial sums, the corrector of one grain, and the
serial end of a step (fault record and accumulators)."""

# No "from __future__ import annotations": Taichi reads ti.template() annotations as objects.

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import taichi as ti

from tmill.engine.kernels import StepParts
from tmill.engine.spec import Spec
from tmill.engine.state import FAULT_NAN, FAULT_OVERLAP, State

#: Grains per block of the predictor and, for "pairs", of the corrector (the unit of the torque
#: and dissipation partial sums): many blocks per GPU, few enough that the serial reduction over
#: blocks stays negligible.
BLOCK = 64


@dataclass(frozen=True)
class StepEnd:
    """Fields: ``part`` (per block: drum torque, P_n, P_t, largest squared displacement),
    ``maxd2`` (the step's largest squared displacement, cm²), ``active`` (a scheme's run flag).
    Functions: ``max_of_blocks()``, ``correct_grain(i, then_predict) -> d2``,
    ``finish(step, omega, torque, power_n, power_t, largest_d2)``."""

    part: Any
    maxd2: Any
    active: Any
    nblocks: int
    max_of_blocks: Callable
    correct_grain: Callable
    finish: Callable


def make_step_end(spec: Spec, st: State, f: StepParts, fb: ti.FieldsBuilder) -> StepEnd:
    n = spec.n
    nblocks = (n + BLOCK - 1) // BLOCK
    # The per-block maximum, not a float atomic on one address: the cores would pass that
    # cache line back and forth for every grain.
    part = ti.Vector.field(4, ti.f64)
    maxd2, active = ti.field(ti.f64), ti.field(ti.i32)
    # Scalars first, as in State (state.py: the field layout); capacity arrays last.
    fb.place(maxd2, active)
    fb.dense(ti.i, nblocks).place(part)
    pos, record_fault = f.access.pos, f.access.record_fault
    acceleration_of, correct_and_test = f.stepping.acceleration_of, f.stepping.correct_and_test
    add_step_sums, crossings = f.stepping.add_step_sums, spec.crossing_correction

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
        add_step_sums(torque, omega, power_n, power_t)
        st.steps_done[None] += 1

    return StepEnd(part=part, maxd2=maxd2, active=active, nblocks=nblocks,
                   max_of_blocks=max_of_blocks, correct_grain=correct_grain, finish=finish)
