"""LAMMPS ``pair_style gran/hooke/history``: the linear spring–dashpot normal force and a
tangential spring with Coulomb truncation (contacts.history)."""

from collections.abc import Callable

from tmill.engine.contacts import ContactLaw
from tmill.engine.contacts.history import make_history_law
from tmill.engine.spec import Spec


def make(spec: Spec, coeffs: Callable) -> ContactLaw:
    return make_history_law(spec, coeffs, hertz=False)
