"""The per-grain half of a step: accelerations, the corrector with the blow-up test, the
predictor sweep and the corrector sweep of the serial step."""

# No "from __future__ import annotations": Taichi reads ti.func annotations as objects.

from collections.abc import Callable
from dataclasses import dataclass

import taichi as ti

from tmill.engine.access import GrainAccess
from tmill.engine.integrators import Integrator
from tmill.engine.neighbours import Neighbours
from tmill.engine.spec import Spec
from tmill.engine.state import FAULT_NAN, State, live_count


@dataclass(frozen=True)
class Stepping:
    """``acceleration_of(i, f)`` and ``acceleration(i)``: (a_x, a_y, α) under a force and
    torque (gravity included); ``correct_and_test(i, a, then_predict)``: correct, maybe
    predict, return the squared displacement since the list build (not finite after a
    blow-up); ``predict_all()`` and ``correct_all(step, then_predict)``: the serial sweeps;
    ``add_step_sums(torque, omega, power_n, power_t)``: one step's drum torque (dyn cm) and
    dissipation rates (erg/s) into the run's accumulators (torque average, wall work, ledger)."""

    acceleration_of: Callable
    acceleration: Callable
    correct_and_test: Callable
    predict_all: Callable
    correct_all: Callable
    add_step_sums: Callable


def make_stepping(spec: Spec, st: State, access: GrainAccess, integ: Integrator,
                  nb: Neighbours) -> Stepping:
    gravity, crossings = spec.gravity, spec.crossing_correction
    live = live_count(spec, st)
    dt, track = spec.dt, spec.track_dissipation
    q = st.q

    @ti.func
    def acceleration_of(i, f):
        a = ti.Vector([f[0] * st.inv_mass[i], f[1] * st.inv_mass[i], f[2] * st.inv_inertia[i]])
        if ti.static(gravity != 0.0):
            a[1] -= gravity
        return a

    @ti.func
    def acceleration(i):
        return acceleration_of(i, st.force[i])

    @ti.func
    def moved2(p, i):
        """Squared distance (cm²) from grain i's list-build position to ``p`` = (x, y, φ),
        its predicted position; not finite (NaN or ∞) when the grain has blown up. The one
        blow-up test of the serial and the parallel step: a NaN or infinity anywhere in a
        grain's Nordsieck values reaches its predicted (x, y, φ), and the test is one
        comparison on the distance the list criterion needs anyway (docs/model.md)."""
        d = ti.Vector([p[0], p[1]]) - st.x_ref[i]
        # + 0 φ: the same number unless φ is NaN or ±∞ (then NaN).
        return d.dot(d) + 0.0 * p[2]

    @ti.func
    def correct_and_test(i, a, then_predict):
        """Correct grain i under acceleration ``a``, predict its next step if
        ``then_predict``, and return ``moved2`` of the (would-be) predicted position:
        bitwise the same whether or not the prediction is stored."""
        integ.correct(i, a)
        d2 = 0.0
        if then_predict:
            integ.predict(i)
            d2 = moved2(q[0, i], i)
        else:
            d2 = moved2(integ.predicted(i), i)
        return d2

    @ti.func
    def predict_all():
        maxd2 = 0.0
        for i in range(live()):
            integ.predict(i)
            maxd2 = ti.max(maxd2, nb.displacement2(i))
        return maxd2

    @ti.func
    def correct_all(step, then_predict):
        """Correct every grain; with ``then_predict`` also predict its next step while its
        state is in registers (one pass over memory instead of two; same arithmetic, so
        bitwise the same as separate loops). Returns the largest squared displacement
        since the list build (of the predicted positions). ``then_predict`` is a run-time
        flag: a template would compile the loop twice, and compiling is start-up time."""
        maxd2 = 0.0
        for i in range(live()):
            if ti.static(crossings):
                st.x_prev[i] = access.pos(i)  # where this step's forces were evaluated
            d2 = correct_and_test(i, acceleration(i), then_predict)
            if not d2 < ti.math.inf:
                access.record_fault(FAULT_NAN, step, i, 0.0)
            maxd2 = ti.max(maxd2, d2)

        return maxd2

    @ti.func
    def add_step_sums(torque, omega, power_n, power_t):
        st.torque_sum[None] += torque
        st.torque_steps[None] += 1
        st.work[None] += torque * omega * dt
        if ti.static(track):
            st.diss_n[None] += power_n * dt
            st.diss_t[None] += power_t * dt

    return Stepping(acceleration_of=acceleration_of, acceleration=acceleration,
                    correct_and_test=correct_and_test, predict_all=predict_all,
                    correct_all=correct_all, add_step_sums=add_step_sums)
