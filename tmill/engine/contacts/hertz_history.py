"""LAMMPS ``pair_style gran/hertz/history``: hooke_history's normal and tangential forces
scaled by √(ξ R_eff), R_eff = R_i R_j/(R_i + R_j) for a pair, R_i at a straight wall and
R_i R_D/(R_D − R_i) inside the drum of radius R_D (LAMMPS's curved-wall radius)."""

from collections.abc import Callable

from tmill.engine.contacts import ContactLaw
from tmill.engine.contacts.history import make_history_law
from tmill.engine.spec import Spec


def make(spec: Spec, coeffs: Callable) -> ContactLaw:
    return make_history_law(spec, coeffs, hertz=True)
