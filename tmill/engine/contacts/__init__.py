"""Contact laws: one module per law, each giving a :class:`ContactLaw` bundle of Taichi functions.

A law knows nothing about how it is applied (grain pairs, the drum, straight walls): the force
routines (forces.py) and the boundaries (boundaries/) call it with the contact's kinematics. To
add a law: a module here with ``make(spec) -> ContactLaw`` and one line in :data:`LAWS`; the
kernels compile only the law the scene selects (``Spec.contact_law``).
"""

# No "from __future__ import annotations": Taichi reads ti.func annotations as objects.

from collections.abc import Callable
from dataclasses import dataclass, replace

import taichi as ti

from tmill.engine.spec import Spec
from tmill.engine.state import State


@dataclass(frozen=True)
class ContactLaw:
    """A pair law as Taichi functions, specialised for one scene.

    ``law(xi, vn, gt, meff, pk) -> (F_N, F_T, P_n, P_t)``: overlap ``xi`` (cm), normal
    velocity ``vn`` = (v_i − v_j)·n (cm/s, negative when approaching), relative surface
    velocity along t ``gt`` (cm/s), effective mass ``meff`` (g), the pair of materials ``pk``
    (:func:`pair_index`; ignored with one material); forces on i along n and t (dyn) and the
    powers dissipated in the normal and the tangential direction (erg/s, ≥ 0, for the ledger).

    ``onset(xi, xi_prev, touching, crossed, vn, meff, pk) -> (dF_N, dP_n)``: the one-step
    correction of the normal force (dyn) and its dissipation rate (erg/s) where the force is
    not smooth in time (contacts.crossing).

    ``history``: values of per-contact state the law keeps (0: memoryless). A law with
    history has the signature ``law(xi, vn, gt, meff, reff, shear, pk) -> (F_N, F_T, P_n,
    P_t, shear')``: ``reff`` the contact's effective radius (cm; read by Hertz only), ``shear`` the
    contact's tangential spring ξ_t (cm, along t) before this evaluation and ``shear'`` after
    it; P_t is then the tangential force's power on the relative motion (the spring's stored
    energy included).

    ``pair_index(i, j)`` and ``wall_index(i)``: the ``pk`` of grains in slots i and j, and of
    grain i at a wall (set by :func:`make_contact_law`).
    """

    law: Callable
    onset: Callable
    history: int = 0
    pair_index: Callable | None = None
    wall_index: Callable | None = None


def make_coefficients(spec: Spec, st: State) -> Callable:
    """``coeffs(pk) -> (Y, k_t, γ_N, γ_T, μ)`` of the pair of materials ``pk``: read from
    ``State.coeffs`` with species, else the scene's constants (compiled into the law)."""
    if spec.species:
        table = st.coeffs

        @ti.func
        def per_pair(pk):
            c = table[pk]
            return c[0], c[1], c[2], c[3], c[4]

        return per_pair
    y, kt, gamma_n, gamma_t, mu = (spec.stiffness, spec.stiffness_t, spec.gamma_n,
                                   spec.gamma_t, spec.mu)

    @ti.func
    def constant(pk):
        return y, kt, gamma_n, gamma_t, mu

    return constant


def make_pair_index(spec: Spec, st: State) -> Callable:
    """``pair_index(i, j)`` of grains in slots i, j, and ``wall_index(i)`` of grain i with the
    walls' material (the last): row-major indices into the coefficient table; 0 with one
    material."""
    m, species = spec.materials, spec.species

    @ti.func
    def pair_index(i, j):
        k = 0
        if ti.static(species):
            k = st.species[i] * m + st.species[j]
        return k

    @ti.func
    def wall_index(i):
        k = 0
        if ti.static(species):
            k = st.species[i] * m + m - 1
        return k

    return pair_index, wall_index


def _haff_werner(spec: Spec, coeffs: Callable) -> ContactLaw:
    from tmill.engine.contacts import haff_werner

    return haff_werner.make(spec, coeffs)


def _hooke_history(spec: Spec, coeffs: Callable) -> ContactLaw:
    from tmill.engine.contacts import hooke_history

    return hooke_history.make(spec, coeffs)


def _hertz_history(spec: Spec, coeffs: Callable) -> ContactLaw:
    from tmill.engine.contacts import hertz_history

    return hertz_history.make(spec, coeffs)


#: Law name → its factory ``(spec, coeffs) -> ContactLaw`` (coeffs: make_coefficients).
LAWS: dict[str, Callable[[Spec, Callable], ContactLaw]] = {
    "haff_werner": _haff_werner,
    "hooke_history": _hooke_history,
    "hertz_history": _hertz_history,
}


def make_contact_law(spec: Spec, st: State) -> ContactLaw:
    """The bundle of the law ``spec.contact_law`` names, with the scene's coefficients."""
    pair_index, wall_index = make_pair_index(spec, st)
    law = LAWS[spec.contact_law](spec, make_coefficients(spec, st))
    return replace(law, pair_index=pair_index, wall_index=wall_index)
