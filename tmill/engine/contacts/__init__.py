"""Contact laws: one module per law, each giving a :class:`ContactLaw` bundle of Taichi functions.

A law knows nothing about how it is applied (grain pairs, the drum, straight walls): the force
routines (forces.py) and the boundaries (boundaries/) call it with the contact's kinematics. To
add a law: a module here with ``make(spec) -> ContactLaw`` and one line in :data:`LAWS`; the
kernels compile only the law the scene selects (``Spec.contact_law``).
"""

# No "from __future__ import annotations": Taichi reads ti.func annotations as objects.

from collections.abc import Callable
from dataclasses import dataclass

from tmill.engine.spec import Spec


@dataclass(frozen=True)
class ContactLaw:
    """A pair law as Taichi functions, specialised for one scene.

    ``law(xi, vn, gt, meff) -> (F_N, F_T, P_n, P_t)``: overlap ``xi`` (cm), normal velocity
    ``vn`` = (v_i − v_j)·n (cm/s, negative when approaching), relative surface velocity along t
    ``gt`` (cm/s), effective mass ``meff`` (g); forces on i along n and t (dyn) and the powers
    dissipated in the normal and the tangential direction (erg/s, ≥ 0, for the energy ledger).

    ``onset(xi, xi_prev, touching, crossed, vn, meff) -> (dF_N, dP_n)``: the one-step correction
    of the normal force (dyn) and its dissipation rate (erg/s) where the force is not smooth in
    time (contacts.crossing).

    ``history``: values of per-contact state the law keeps (0: memoryless). A law with
    history has the signature ``law(xi, vn, gt, meff, reff, shear) -> (F_N, F_T, P_n, P_t,
    shear')``: ``reff`` the contact's effective radius (cm; read by Hertz only), ``shear`` the
    contact's tangential spring ξ_t (cm, along t) before this evaluation and ``shear'`` after
    it; P_t is then the tangential force's power on the relative motion (the spring's stored
    energy included).
    """

    law: Callable
    onset: Callable
    history: int = 0


def _haff_werner(spec: Spec) -> ContactLaw:
    from tmill.engine.contacts import haff_werner

    return haff_werner.make(spec)


def _hooke_history(spec: Spec) -> ContactLaw:
    from tmill.engine.contacts import hooke_history

    return hooke_history.make(spec)


def _hertz_history(spec: Spec) -> ContactLaw:
    from tmill.engine.contacts import hertz_history

    return hertz_history.make(spec)


#: Law name → its factory.
LAWS: dict[str, Callable[[Spec], ContactLaw]] = {
    "haff_werner": _haff_werner,
    "hooke_history": _hooke_history,
    "hertz_history": _hertz_history,
}


def make_contact_law(spec: Spec) -> ContactLaw:
    """The bundle of the law ``spec.contact_law`` names."""
    return LAWS[spec.contact_law](spec)
