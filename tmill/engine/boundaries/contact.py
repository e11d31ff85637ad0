"""The contact law applied between a grain and a wall (the drum, a straight wall)."""

# No "from __future__ import annotations": Taichi reads ti.template() annotations as objects.

from collections.abc import Callable

import taichi as ti

from tmill.engine.access import GrainAccess
from tmill.engine.contacts import ContactLaw
from tmill.engine.spec import Spec
from tmill.engine.state import State


def make_wall_contact(spec: Spec, st: State, access: GrainAccess,
                      contact: ContactLaw) -> Callable:
    """``wall_contact(i, step, xi, xi_prev, ri, vi, nrm, wall_v, code, rec, par) -> (f, F_T,
    P_n, P_t)``: grain i against a wall with inward normal ``nrm`` and surface velocity
    ``wall_v`` (cm/s) at the contact point, overlap ``xi`` now and ``xi_prev`` at the previous
    force evaluation (cm), radius ``ri`` (cm), velocity ``vi`` = (v_x, v_y, ω); m_eff = m_i.
    Returns the force and torque on i (F_x, F_y, τ; dyn, dyn cm), F_T (dyn) and the dissipation
    rates (erg/s). ``code`` is the wall's partner index in the frame's contact list."""
    law, onset = contact.law, contact.onset
    tangential, crossings = spec.tangential, spec.crossing_correction
    mass = st.mass

    @ti.func
    def wall_contact(i, step, xi, xi_prev, ri, vi, nrm, wall_v, code, rec: ti.template(),
                     par: ti.template()):
        meff = mass[i]
        dv = ti.Vector([vi[0], vi[1]]) - wall_v
        vn = dv.dot(nrm)
        t = ti.Vector([-nrm[1], nrm[0]])
        gt = 0.0
        if ti.static(tangential):
            gt = dv.dot(t) - ri * vi[2]
        fn, ft, pn, pt = 0.0, 0.0, 0.0, 0.0
        touching = xi > 0.0
        if touching:
            fn, ft, pn, pt = law(xi, vn, gt, meff)
            access.flag_overlap(step, i, xi, ri, par)
            if ti.static(rec):
                st.pressure[i] += fn
                access.record_contact(i, code, fn, ft)
        if ti.static(crossings and not rec):
            dfn, dpn = onset(xi, xi_prev, touching, touching != (xi_prev > 0.0), vn, meff)
            fn, pn = fn + dfn, pn + dpn
        f = fn * nrm + ft * t
        return ti.Vector([f[0], f[1], -ri * ft]), ft, pn, pt

    return wall_contact
