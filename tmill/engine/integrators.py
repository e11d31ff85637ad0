"""Time integrators as Taichi functions over one grain, in scaled Nordsieck form.

``q[k, i] = (Δt^k / k!) d^k(x, y, φ)/dt^k``. Gear's 5th-order predictor–corrector (6 values):
predict with Pascal's triangle, evaluate forces at the predicted state, then correct every order
with Δ = (Δt²/2) a − q₂ᵖ: q_k += c_k Δ. Velocity Verlet (kick–drift–kick) stores x, v Δt and
a Δt²/2 in q₀..q₂ so both schemes share the state layout; its forces are evaluated with the
half-step velocity, as in LAMMPS' nve/sphere.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import taichi as ti

from tmill.engine.spec import Spec
from tmill.engine.state import State


@dataclass(frozen=True)
class Integrator:
    """``predict(i)``, ``correct(i, a)``, ``velocity(i)`` and ``predicted(i)`` of one scheme.

    ``a`` is the (a_x, a_y, α) acceleration vector in cm/s² and rad/s²; ``velocity(i)`` gives
    (v_x, v_y, ω) at the point where forces are evaluated; ``predicted(i)`` is the (x, y, φ)
    (cm, rad) that ``predict(i)`` stores (it computes it so), without changing the state.
    """

    predict: Callable
    correct: Callable
    velocity: Callable
    predicted: Callable


def make_integrator(spec: Spec, st: State) -> Integrator:
    """The :class:`Integrator` of the scene's scheme (Gear or Verlet)."""
    q = st.q
    dt = spec.dt
    half_dt2 = 0.5 * dt * dt
    inv_dt = 1.0 / dt

    if spec.scheme == "gear5":
        c0, c1, c2, c3, c4, c5 = spec.gear_c

        @ti.func
        def predicted(i):
            return q[0, i] + q[1, i] + q[2, i] + q[3, i] + q[4, i] + q[5, i]

        @ti.func
        def predict(i):
            x = predicted(i)
            q1, q2, q3, q4, q5 = q[1, i], q[2, i], q[3, i], q[4, i], q[5, i]
            q[0, i] = x
            q[1, i] = q1 + 2.0 * q2 + 3.0 * q3 + 4.0 * q4 + 5.0 * q5
            q[2, i] = q2 + 3.0 * q3 + 6.0 * q4 + 10.0 * q5
            q[3, i] = q3 + 4.0 * q4 + 10.0 * q5
            q[4, i] = q4 + 5.0 * q5

        # Plain stores, never ``+=`` on a field: in a parallel loop Taichi compiles ``+=`` to an
        # atomic (a compare-and-swap loop for f64) unless the index is the loop's own.
        @ti.func
        def correct(i, a):
            delta = half_dt2 * a - q[2, i]
            q[0, i] = q[0, i] + c0 * delta
            q[1, i] = q[1, i] + c1 * delta
            q[2, i] = q[2, i] + c2 * delta
            q[3, i] = q[3, i] + c3 * delta
            q[4, i] = q[4, i] + c4 * delta
            q[5, i] = q[5, i] + c5 * delta

    else:

        @ti.func
        def predicted(i):
            return q[0, i] + (q[1, i] + q[2, i])  # drift with the half-kicked velocity

        @ti.func
        def predict(i):
            x = predicted(i)
            q[1, i] = q[1, i] + q[2, i]  # half kick with the old acceleration
            q[0, i] = x

        @ti.func
        def correct(i, a):
            q[2, i] = half_dt2 * a
            q[1, i] = q[1, i] + q[2, i]  # second half kick

    @ti.func
    def velocity(i):
        return q[1, i] * inv_dt

    return Integrator(predict=predict, correct=correct, velocity=velocity, predicted=predicted)
