"""The tangential spring of LAMMPS's granular history laws, shared by hooke_history and
hertz_history.

Per contact a shear displacement ξ_t (cm) is kept: at each force evaluation it grows by
∫g_t dt over the step, is projected into the current tangent plane, and gives F_T = −s (k_t ξ_t
+ m_eff γ_T g_t) with s = 1 (Hooke) or √(ξ R_eff) (Hertz). Where |F_T| > μ|F_N| the force is
truncated to the cap and ξ_t rescaled so that the spring alone, with the same dashpot term,
gives the cap: ξ_t ← (cap/|F_T|)(ξ_t + m_eff γ_T g_t/k_t) − m_eff γ_T g_t/k_t — exactly LAMMPS's
``pair gran/hooke/history`` (pair_gran_hooke_history.cpp), in the plane of the discs.
The normal force is the linear spring–dashpot, scaled by s as well for Hertz.

The step's ∫g_t dt (tmill): LAMMPS adds g_t Δt with Verlet's half-step velocity, the midpoint
rule, and so does tmill's Verlet. Gear evaluates forces with the velocity at the end of the
step, where g_t Δt is a right Riemann sum: the spring would lead by ½ g_t Δt, an artificial
tangential dashpot k_t Δt/(2 m_eff) (28 % of γ_T = 400 /s at Δt = 5 µs for an R = 0.08 cm
disc on a wall). Under Gear the force takes the trapezoid, ξ_t = stored + ½ g_t Δt, and the
stored value is the spring half a step ahead, ξ_t + ½ g_t Δt, which is what the next
trapezoid needs. With the crossing correction on, a new contact's spring starts from the time
since touch, ξ/|v_n| (the overlap grew at |v_n|), instead of a whole step, and from the value
LAMMPS's rescaling gives it at touch, where F_N is the normal dashpot's alone: zero, or on the
cap where m_eff γ_T |g_t| > μ m_eff γ_N |v_n| (the contact slides from touch).
"""

# No "from __future__ import annotations": Taichi reads ti.func annotations as objects.

from collections.abc import Callable

import taichi as ti

from tmill.engine.contacts import ContactLaw
from tmill.engine.contacts.crossing import make_crossing_correction
from tmill.engine.spec import Spec


def make_history_law(spec: Spec, coeffs: Callable, hertz: bool) -> ContactLaw:
    """The history law of ``spec`` (Hertz scaling if ``hertz``) with the coefficients
    ``coeffs(pk)`` of a pair of materials, as a :class:`ContactLaw` with ``history = 2`` (ξ_t
    as a 2-vector); see ContactLaw for the arguments."""
    clamp, tangential, dt = spec.clamp_normal, spec.tangential, spec.dt
    # A pair without a spring (k_t = 0) has a plain dashpot capped by Coulomb.
    spring = spec.stiffness_t > 0.0 or any(c[1] > 0.0 for c in spec.coeffs)
    # Gear stores the spring half a step ahead (module docstring); Verlet's is already the
    # midpoint rule's.
    lead = 0.5 * dt if spec.scheme == "gear5" else 0.0
    onsets = spec.crossing_correction

    @ti.func
    def spring_now(xi, vn, gt, meff, shear, pk):
        """ξ_t at this evaluation (cm) from the stored ``shear``: + ½ g_t Δt (Gear) or g_t Δt
        (Verlet); a new contact (no spring yet) only over the time since touch, from the
        spring it took at touch."""
        s = shear + gt * (dt - lead)
        if shear == 0.0:
            since = dt
            s0 = 0.0
            if ti.static(onsets):
                if vn < 0.0:
                    since = ti.min(xi / -vn, dt)
                    if ti.static(spring):
                        _kn, kt, gamma_n, gamma_t, mu = coeffs(pk)
                        # At touch F_N is its dashpot's alone (Hertz scales both alike): a
                        # tangential dashpot above μ of it starts on the cap, the spring
                        # rescaled to hold it there, and in general sticks from there at
                        # once (the cap grows faster); left to the step's end, the rescaled
                        # spring was a step late and ε_t off at first order (docs/model.md).
                        excess = meff * (gamma_t * ti.abs(gt) + mu * gamma_n * vn)
                        if excess > 0.0 and kt > 0.0:
                            s0 = -ti.math.sign(gt) * excess / kt
            s = s0 + gt * since
        return s

    @ti.func
    def normal(xi, vn, meff, scale, pk):
        kn, _kt, gamma_n, _gamma_t, _mu = coeffs(pk)
        fn = scale * (kn * xi - meff * gamma_n * vn)
        if ti.static(clamp):
            fn = ti.max(fn, 0.0)
        # The dashpot's share of the normal power: spring part minus the force, times v_n.
        return fn, (scale * kn * xi - fn) * vn

    @ti.func
    def law(xi, vn, gt, meff, reff, shear, pk):
        _kn, kt, _gamma_n, gamma_t, mu = coeffs(pk)
        scale = 1.0
        if ti.static(hertz):
            scale = ti.sqrt(ti.max(xi, 0.0) * reff)
        fn, pn = normal(xi, vn, meff, scale, pk)
        ft = 0.0
        s = shear
        if ti.static(tangential):
            s = spring_now(xi, vn, gt, meff, shear, pk)
            damp = meff * gamma_t * gt
            ft = -scale * (kt * s + damp)
            cap = mu * ti.abs(fn)
            mag = ti.abs(ft)
            if mag > cap:
                if ti.static(spring) and kt > 0.0:
                    if s != 0.0:
                        s = (cap / mag) * (s + damp / kt) - damp / kt
                        ft *= cap / mag
                    else:
                        ft = 0.0
                else:
                    ft *= cap / mag
            s += lead * gt  # stored half a step ahead under Gear
        # −F_T g_t: the work the tangential force takes from the grains, the part stored in
        # the spring included (it is returned or lost by the truncation before release).
        return fn, ft, pn, -ft * gt, s

    @ti.func
    def normal_law(xi, vn, gt, meff, pk):
        """The normal force alone, in the memoryless signature the crossing correction
        evaluates at ξ = 0 (where Hooke's is −m_eff γ_N v_n)."""
        fn, pn = normal(xi, vn, meff, 1.0, pk)
        return fn, 0.0, pn, 0.0

    @ti.func
    def no_onset(xi, xi_prev, touching, crossed, vn, gt, meff, pk):
        return 0.0, 0.0, 0.0, 0.0

    # Hertz's normal force rises from zero as ξ^{3/2} with no jump and no kink to correct.
    onset = no_onset if hertz else make_crossing_correction(spec, normal_law, coeffs)
    return ContactLaw(law=law, onset=onset, history=2)
