"""The tangential force's jump where a contact starts and ends, corrected like the normal one.

Oblique impacts in their two limits — sticking (viscous friction throughout, g_t/g_n → 0) and
sliding (Coulomb throughout, g_t/g_n ≫ 3μ(1 + e_n)) — against the independent RK4 reference
(tmill/validation/reference.py, 4000 steps per contact, converged far below these bounds), at
eight phases of the contact's start within a step, for grain pairs and a wall, with F_N clamped
and not. Uncorrected, the jump costs an error of first order in Δt whose sign follows the phase
(3·10⁻³ at Δt = t_c/100); corrected, what remains is second order."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from tmill.validation import cases
from tmill.validation.cases import Impact
from tmill.validation.exact import HeadOn
from tmill.validation.reference import reference_impacts

R, G_N = 0.08, 1.0  # cm, cm/s
LIMITS = {"sticking": 1e-3, "sliding": 20.0}  # g_t/g_n
PHASES = np.linspace(0.0, 1.0, 6, endpoint=False)


@functools.cache
def _run(clamp: bool, steps_per_contact: float) -> dict[tuple[str, str], np.ndarray]:
    """ε_t error against the reference for every (kind, limit), one scene per call; Δt from
    the wall impact's head-on t_c (the pair's is √2 shorter: fewer steps per contact)."""
    m = 2.5 * math.pi * R * R
    dt = HeadOn(8e6, 800.0, m, G_N).contact_time() / steps_per_contact
    keys = [(kind, limit) for kind in ("pair", "wall") for limit in LIMITS]
    items = [Impact(kind, R, R if kind == "pair" else 0.0, G_N, G_N * LIMITS[limit], ph)
             for kind, limit in keys for ph in PHASES]
    got = np.array([r.restitution_t for r in cases.impacts(items, dt, clamp=clamp)])
    ref = reference_impacts(np.array([k == "wall" for k, _ in keys]), R, R, G_N,
                            np.array([G_N * LIMITS[lim] for _, lim in keys]), clamp=clamp)
    err = got.reshape(len(keys), len(PHASES)) - ref.restitution_t[:, None]
    return dict(zip(keys, err, strict=True))


@pytest.mark.parametrize("clamp", [False, True], ids=["free", "clamped"])
def test_both_limits_at_a_hundred_steps_per_contact(clamp):
    errors = _run(clamp, 100.0)
    for key, err in errors.items():
        # 5·10⁻⁴: the bound asked of the limits at t_c/100; measured ≤ 4·10⁻⁵.
        assert np.abs(err).max() < 5e-4, (key, err)


@pytest.mark.slow
def test_the_limits_converge_at_second_order():
    coarse, fine = _run(False, 50.0), _run(False, 100.0)
    for key in coarse:
        # Halving Δt divides a second-order error by ~4; 2.5 leaves room for the phase mix.
        assert np.abs(fine[key]).max() < np.abs(coarse[key]).max() / 2.5, key
