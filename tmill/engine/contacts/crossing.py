"""The crossing correction of a spring–dashpot normal force: the impulse that sampling misses
where a contact starts and ends.

The dashpot makes the normal force jump by −m_eff γ_N v_n where a contact starts and ends, and
its spring part has a kink there; an integrator that samples forces once per step sees the jump
at a step boundary instead of where it happens, an O(γ_N Δt) error in e_n that depends on the
phase of the crossing within the step (docs/accuracy.md). :func:`make_crossing_correction` gives
the missing impulse as a one-step correction of the normal force, exact to O(Δt²) in the
impulse (docs/model.md). Any law whose normal force is F_N = Yξ − m_eff γ_N v_n can use it.
"""

from __future__ import annotations

import taichi as ti

from tmill.engine.spec import Spec

#: Largest ω₀Δt at which the crossing correction is applied: beyond it the expansion in Δt
#: over-corrects (head-on impacts with Verlet, docs/model.md). Gear's scene bound is 0.30.
RESOLVED = 0.6


def make_crossing_correction(spec: Spec, law, coeffs):
    """Return ``onset(xi, xi_prev, touching, crossed, vn, meff, pk) -> (dF_N, dP_n)``, the
    one-step
    correction of the normal force of a contact (dyn) and of its dashpot power (erg/s) where the
    force is not smooth in time; ``xi`` and ``xi_prev`` are the overlaps now and at the previous
    force evaluation (cm), ``touching`` = ``xi > 0`` and ``crossed`` = the overlap changed sign
    in between (the caller knows both from its own distance tests, which must decide exactly
    as it decided whether to apply the law). It combines the two corrections below.

    ``crossing(u, sign, vn, meff) -> (dF_N, dP_n)``: a contact that started (``sign`` = +1) or
    ended (−1) a fraction ``u`` ∈ [0, 1] of a step ago, where its overlap crossed zero, gets
    δF_N = sign·[F₀(u − ½) + Ḟ₀ Δt (u(u − 1)/2 − 1/12)] at the first step after the crossing,
    with F₀ the law at zero overlap and Ḟ₀ = −Y v_n its rate there on the contact side.
    Sampling a force that starts at t − uΔt with trapezoidal weights (Gear's agree to this
    order; Verlet's are trapezoidal) misses exactly that impulse (Euler–Maclaurin at the start
    of the sum); the right-Riemann sum of the dashpot's dissipation misses the same, so its rate
    gets the first-order term too.

    ``force_zero(u, sign, vn, meff) -> dF_N``: with ``clamp_normal`` the normal force also has a
    kink where Yξ − m_eff γ_N v_n crosses zero inside a contact (overlapping at the previous
    evaluation; it may have ended since, the force being extrapolated past ξ = 0); only the Ḟ₀
    term remains. The previous force is taken at the current v_n, exact to first order since
    the contact force, hence its acceleration, is ~0 there.

    The tangential force is left to plain sampling: its cap μ|F_N| passes through zero wherever
    F_N does (just before release, clamped or not), so near the end of a contact F_T is not the
    smooth function a local expansion needs (correcting it like F_N doubled the worst ε_t
    error; docs/model.md). Both corrections are
    expansions in Δt: they are applied only to contacts resolved with ω₀Δt ≤ :data:`RESOLVED`
    (ω₀² = Y/m_eff); coarser contacts (Verlet allows ω₀Δt up to 1.5) keep plain sampling, where
    the expansion would over-correct. ``pk``: the pair of materials (``coeffs(pk)`` gives its
    Y and γ_N). Units: dyn, erg/s.
    """
    dt = spec.dt
    clamp = spec.clamp_normal
    resolved2 = RESOLVED * RESOLVED

    @ti.func
    def weights(u, sign, meff, stiffness):
        w0 = sign * (u - 0.5)
        w1 = sign * dt * (0.5 * u * (u - 1.0) - 1.0 / 12.0)
        if stiffness * dt * dt > resolved2 * meff:
            w0, w1 = 0.0, 0.0
        return w0, w1

    @ti.func
    def crossing(u, sign, vn, meff, pk):
        stiffness, _kt, _gamma_n, _gamma_t, _mu = coeffs(pk)
        fn0, _ft0, pn0, _pt0 = law(0.0, vn, 0.0, meff, pk)
        w0, w1 = weights(u, sign, meff, stiffness)
        rate_n = -stiffness * vn
        if ti.static(clamp):
            if sign < 0.0:
                rate_n = 0.0  # a clamped force is already zero where the overlap ends
        return fn0 * w0 + rate_n * w1, pn0 * w0

    @ti.func
    def force_zero(u, sign, vn, meff, stiffness):
        _w0, w1 = weights(u, sign, meff, stiffness)
        return -stiffness * vn * w1

    @ti.func
    def fraction(now, before):
        """Fraction of the last step since ``before`` → ``now`` crossed zero (linear)."""
        u = 0.0
        if now != before:
            u = ti.min(ti.max(now / (now - before), 0.0), 1.0)
        return u

    @ti.func
    def onset(xi, xi_prev, touching, crossed, vn, meff, pk):
        dfn, dpn = 0.0, 0.0
        if crossed:
            dfn, dpn = crossing(fraction(xi, xi_prev), 1.0 if touching else -1.0, vn, meff, pk)
        if ti.static(clamp):
            if touching != crossed:  # overlapping at the previous evaluation
                stiffness, _kt, gamma_n, _gamma_t, _mu = coeffs(pk)
                f_now = stiffness * xi - meff * gamma_n * vn
                f_prev = stiffness * xi_prev - meff * gamma_n * vn
                if (f_now > 0.0) != (f_prev > 0.0):
                    dfn += force_zero(fraction(f_now, f_prev), 1.0 if f_now > 0.0 else -1.0,
                                      vn, meff, stiffness)
        return dfn, dpn

    return onset
