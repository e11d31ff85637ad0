"""The pair law of Buchholtz & Pöschel (1997), as small Taichi functions.

Normal: F_N = Y ξ − m_eff γ_N v_n (optionally clamped at 0). Tangential (Haff–Werner, no spring,
no history): F_T = −sign(g_t) min(m_eff γ_T |g_t|, μ |F_N|), where g_t is the tangential velocity
of i's surface relative to the partner's at the contact point. Both act on grain i along n (from
the partner to i) and t = (−n_y, n_x); the partner gets the opposite force. Torque on i is
−R_i F_T (lever arm: the full radius), on a partner grain −R_j F_T: the same sign for both.

The law knows nothing about how it is applied (grain pairs, drum, straight walls): kernels.py does.
"""

from __future__ import annotations

import taichi as ti

from tmill.engine.spec import Spec


def make_pair_law(spec: Spec):
    """Return ``law(xi, vn, gt, meff) -> (F_N, F_T, P_n, P_t)`` specialised for ``spec``.

    ``xi`` overlap (cm), ``vn`` = (v_i − v_j)·n (cm/s, negative when approaching), ``gt`` the
    relative surface velocity along t (cm/s), ``meff`` effective mass (g). P_n and P_t are the
    powers dissipated by the normal dashpot and by friction (erg/s, ≥ 0), for the energy ledger.
    """
    stiffness, gamma_n, gamma_t, mu = spec.stiffness, spec.gamma_n, spec.gamma_t, spec.mu
    clamp, tangential = spec.clamp_normal, spec.tangential

    @ti.func
    def law(xi, vn, gt, meff):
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

    return law
