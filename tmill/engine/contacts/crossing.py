"""The crossing correction of a spring–dashpot normal force: the impulse that sampling misses
where a contact starts and ends.

The dashpot makes the normal force jump by −m_eff γ_N v_n where a contact starts and ends, and
its spring part has a kink there; an integrator that samples forces once per step sees the jump
at a step boundary instead of where it happens, an O(γ_N Δt) error in e_n that depends on the
phase of the crossing within the step (docs/accuracy.md). :func:`make_crossing_correction` gives
the missing impulse as a one-step correction of the normal force, exact to O(Δt²) in the
impulse (docs/model.md). Any law whose normal force is F_N = Yξ − m_eff γ_N v_n can use it.

``crossing(u, sign, vn, gt, meff, pk) -> (dF_N, dF_T)``: a contact that started
(``sign`` = +1) or ended (−1) a fraction ``u`` ∈ [0, 1] of a step ago, where its overlap
crossed zero, gets δF_N = sign·[F₀(u − ½) + Ḟ₀ Δt (u(u − 1)/2 − 1/12)] at the first step
after the crossing, with F₀ the law at zero overlap and Ḟ₀ = −Y v_n its rate there on the
contact side. Sampling a force that starts at t − uΔt with trapezoidal weights (Gear's agree to this
order; Verlet's are trapezoidal) misses exactly that impulse (Euler–Maclaurin at the start
of the sum). The sign of the Ḟ₀ term is that expansion's; flipping it makes e_n worse by
an order of magnitude (docs/model.md).

``force_zero(u, sign, vn, meff, stiffness) -> dF_N``: with ``clamp_normal`` the normal
force also has a kink where Yξ − m_eff γ_N v_n crosses zero inside a contact (overlapping
at the previous evaluation; it may have ended since, the force being extrapolated past
ξ = 0); only the Ḟ₀ term remains. The previous force is taken at the current v_n, exact to
first order since the contact force, hence its acceleration, is ~0 there.

The tangential force jumps with the normal one (laws without memory): at onset to its
viscous value −m_eff γ_T g_t, or on the Coulomb branch to ∓μ|F₀| with F_N's kink; at an
unclamped release back from the law's value at ξ = 0. ``crossing`` corrects it with the
same weights, F_T0 (the law at ξ = 0 with the current g_t) in place of F₀ and ±μ Ḟ₀ as its
rate on the Coulomb branch (the viscous branch's rate is smooth). With ``clamp_normal`` a
sticking contact's F_T falls from its viscous value to zero within a tiny time before F_N
reaches zero (the cap μF_N meets it): ``friction_zero`` corrects that as a jump at the
middle of the ramp, fading out for ramps as long as a step, which sampling resolves. This
makes ε_t second order in Δt in the sticking and sliding limits (docs/model.md); between
them the switch of branches inside a contact keeps a first-order part.

The energy ledger books the correction's whole work on the relative motion,
−(δF_N v_n + δF_T g_t), as dissipation. Both corrections are
expansions in Δt: they are applied only to contacts resolved with ω₀Δt ≤ :data:`RESOLVED`
(ω₀² = Y/m_eff); coarser contacts (Verlet allows ω₀Δt up to 1.5) keep plain sampling, where
the expansion would over-correct. ``pk``: the pair of materials (``coeffs(pk)`` gives its
Y, γ_N, γ_T and μ). Units: dyn, erg/s.
"""

from __future__ import annotations

import taichi as ti

from tmill.engine.spec import Spec

#: Largest ω₀Δt at which the crossing correction is applied: beyond it the expansion in Δt
#: over-corrects (head-on impacts with Verlet, docs/model.md). Gear's scene bound is 0.30.
RESOLVED = 0.6
#: dyn: keeps a ratio finite where the normal speed vanishes.
TINY_FORCE = 1e-300


def make_crossing_correction(spec: Spec, law, coeffs):
    """Return ``onset(xi, xi_prev, touching, crossed, vn, gt, meff, pk) -> (dF_N, dP_n, dF_T,
    dP_t)``: the one-step corrections of a contact's normal and tangential force (dyn) where
    they are not smooth in time and the dissipation rates they book (erg/s), as the module's
    docstring describes. ``xi`` and ``xi_prev`` are the overlaps now and at the previous force
    evaluation (cm), ``touching`` = ``xi > 0`` and ``crossed`` = the overlap changed sign in
    between (the caller knows both from its own distance tests, which must decide exactly as
    it decided whether to apply the law); ``vn``, ``gt`` cm/s, ``meff`` g, ``pk`` the pair of
    materials."""
    dt = spec.dt
    clamp = spec.clamp_normal
    # Laws with a tangential spring pass their normal-only law and compile none of the
    # tangential correction (their F_T is not corrected).
    friction = spec.tangential and not spec.history
    resolved2 = RESOLVED * RESOLVED

    @ti.func
    def weights(u, sign, meff, stiffness):
        w0 = sign * (u - 0.5)
        w1 = sign * dt * (0.5 * u * (u - 1.0) - 1.0 / 12.0)
        if stiffness * dt * dt > resolved2 * meff:
            w0, w1 = 0.0, 0.0
        return w0, w1

    @ti.func
    def crossing(u, sign, vn, gt, meff, pk):
        stiffness, _kt, _gamma_n, _gamma_t, mu = coeffs(pk)
        fn0, ft0, _pn0, _pt0 = law(0.0, vn, gt, meff, pk)
        w0, w1 = weights(u, sign, meff, stiffness)
        rate_n = -stiffness * vn
        if ti.static(clamp):
            if sign < 0.0:
                rate_n = 0.0  # a clamped force is already zero where the overlap ends
        dft = 0.0
        if ti.static(friction):
            # F_T jumps with F_N: to its viscous value, or on the Coulomb branch to ∓μ|F_N|,
            # which also inherits F_N's kink (the viscous branch's rate −λF_T is smooth).
            rate_t = 0.0
            if ti.abs(ft0) >= mu * ti.abs(fn0) and ft0 != 0.0:
                rate_t = ti.math.sign(ft0) * ti.math.sign(fn0) * mu * rate_n
            dft = ft0 * w0 + rate_t * w1
        return fn0 * w0 + rate_n * w1, dft

    @ti.func
    def force_zero(u, sign, vn, meff, stiffness):
        _w0, w1 = weights(u, sign, meff, stiffness)
        return -stiffness * vn * w1

    @ti.func
    def friction_zero(u, sign, vn, gt, meff, stiffness, gamma_t, mu):
        """F_T where a clamped F_N passes through zero inside a contact, a fraction ``u`` of
        a step ago: the cap μF_N falls to zero at the rate μY|v_n| and meets a sticking
        contact's viscous force V = m_eff γ_T|g_t| a time δ = V/(μY|v_n|) before. F_T then
        ramps from V to 0 over δ: for δ within the step this is a jump at its midpoint,
        u + δ/(2Δt) steps ago, corrected like a crossing, fading out as δ nears a step;
        sampling resolves a longer ramp (its two kinks are second-order errors)."""
        v = meff * gamma_t * ti.abs(gt)
        ramp = v / (mu * stiffness * ti.abs(vn) * dt + TINY_FORCE)  # δ/Δt
        dft = 0.0
        if ramp < 1.0 and u + 0.5 * ramp <= 1.0:
            w0, _w1 = weights(u + 0.5 * ramp, sign, meff, stiffness)
            dft = -ti.math.sign(gt) * v * w0 * (1.0 - ramp)
        return dft

    @ti.func
    def fraction(now, before):
        """Fraction of the last step since ``before`` → ``now`` crossed zero (linear)."""
        u = 0.0
        if now != before:
            u = ti.min(ti.max(now / (now - before), 0.0), 1.0)
        return u

    @ti.func
    def onset(xi, xi_prev, touching, crossed, vn, gt, meff, pk):
        dfn, dft = 0.0, 0.0
        if crossed:
            dfn, dft = crossing(fraction(xi, xi_prev), 1.0 if touching else -1.0, vn, gt, meff,
                                pk)
        if ti.static(clamp):
            if touching != crossed:  # overlapping at the previous evaluation
                stiffness, _kt, gamma_n, gamma_t, mu = coeffs(pk)
                f_now = stiffness * xi - meff * gamma_n * vn
                f_prev = stiffness * xi_prev - meff * gamma_n * vn
                if (f_now > 0.0) != (f_prev > 0.0):
                    u, sign = fraction(f_now, f_prev), 1.0 if f_now > 0.0 else -1.0
                    dfn_zero = force_zero(u, sign, vn, meff, stiffness)
                    dfn += dfn_zero
                    if ti.static(friction):
                        dft += friction_zero(u, sign, vn, gt, meff, stiffness, gamma_t, mu)
        # The ledger books the correction's whole work on the relative motion (the dashpot's
        # missed share and the Ḟ₀ term's): the ledger then closes to the integrator's
        # consistency, not to first order (docs/model.md).
        return dfn, -dfn * vn, dft, -dft * gt

    return onset
