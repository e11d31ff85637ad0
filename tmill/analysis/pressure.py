"""The per-grain pressure the analysis uses: P_i with or without the grain's wall contacts.

The engine records P_i = Σ_j F^N_ij over *all* contacts of grain i, the drum and straight walls
included (``/particles/grains/pressure``, dyn), and the contact list with wall rows j < 0. The
paper's P_i = Σ_j F^N_ij (its eq. for the pressure) lets "the index j run over all neighbors of
the i-th particle" and says nothing of the wall; **(tmill)** counts the wall as a neighbour by
default. Without the walls P_i is recovered from the
contact list (docs/analysis.md, "Pressure with or without the walls").
"""

from __future__ import annotations

import numpy as np

from tmill.frame import Contacts

__all__ = ["grain_pressure"]


def grain_pressure(pressure: np.ndarray, contacts: Contacts, walls: bool = True) -> np.ndarray:
    """P_i (N,) in dyn: the recorded ``pressure`` (N,) as it is if ``walls``, else less the normal
    force F_N (dyn) of each of the grain's wall contacts (rows with j < 0).

    Subtracting the wall rows, rather than summing the grain–grain rows afresh, leaves a grain
    without wall contacts at its recorded value bit for bit; the two agree to round-off, since
    the engine's P_i is the sum of the recorded rows.
    """
    p = np.asarray(pressure, dtype=np.float64)
    if walls:
        return p
    wall = np.asarray(contacts.j) < 0
    if not wall.any():
        return p
    grains = np.asarray(contacts.i)[wall]
    return p - np.bincount(grains, np.asarray(contacts.fn, dtype=np.float64)[wall],
                           minlength=p.shape[0])
