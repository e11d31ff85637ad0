"""The pair law of Buchholtz & Pöschel (1997): a linear spring–dashpot normal force and
Haff–Werner friction.

Normal: F_N = Y ξ − m_eff γ_N v_n (optionally clamped at 0). Tangential (no spring, no history):
F_T = −sign(g_t) min(m_eff γ_T |g_t|, μ |F_N|), where g_t is the tangential velocity of i's
surface relative to the partner's at the contact point. Both act on grain i along n (from the
partner to i) and t = (−n_y, n_x); the partner gets the opposite force. Torque on i is −R_i F_T
(lever arm: the full radius), on a partner grain −R_j F_T: the same sign for both.
"""

# No "from __future__ import annotations": Taichi reads ti.func annotations as objects.

from collections.abc import Callable

import taichi as ti

from tmill.engine.contacts import ContactLaw
from tmill.engine.contacts.crossing import make_crossing_correction
from tmill.engine.spec import Spec


def make(spec: Spec, coeffs: Callable) -> ContactLaw:
    """The law and its crossing correction, specialised for ``spec``, with the coefficients
    ``coeffs(pk)`` of a pair of materials (see :class:`ContactLaw` for the arguments and
    units)."""
    clamp, tangential = spec.clamp_normal, spec.tangential

    @ti.func
    def law(xi, vn, gt, meff, pk):
        stiffness, _kt, gamma_n, gamma_t, mu = coeffs(pk)
        fn = stiffness * xi - meff * gamma_n * vn
        if ti.static(clamp):
            fn = ti.max(fn, 0.0)
        ft = 0.0
        if ti.static(tangential):
            cap = mu * ti.abs(fn)
            # −m_eff γ_T g_t capped at ±μ|F_N| is exactly −sign(g_t) min(m_eff γ_T |g_t|, μ|F_N|).
            ft = ti.min(ti.max(-meff * gamma_t * gt, -cap), cap)
        # Dissipation: (Yξ − F_N) v_n is the dashpot's share of the normal power (it reduces to
        # m_eff γ_N v_n² without the clamp); −F_T g_t is friction's share.
        pn = (stiffness * xi - fn) * vn
        pt = -ft * gt
        return fn, ft, pn, pt

    return ContactLaw(law=law, onset=make_crossing_correction(spec, law, coeffs))
