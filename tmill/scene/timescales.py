"""Time scales of a scene's contacts: contact duration, stability bound on dt, recommended dt.

Shared by the scene check (a dt beyond the bound is refused), the guards (a blown-up run names a
safe dt) and the exact references. Units: s, g, g/s².
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tmill.errors import SceneError
from tmill.scene.model import ContactSection, IntegratorSection, SceneConfig

#: Largest ω₀Δt for the stiffest contact: Gear's 5th-order predictor–corrector on an undamped
#: oscillator is stable up to ω₀Δt ≈ 0.31, velocity Verlet up to 2; the bounds keep a margin for
#: the dashpot and the wall (docs/accuracy.md).
STABILITY_LIMIT = {"gear5": 0.30, "verlet": 1.5}
#: Recommended resolution of the shortest contact (steps per contact time), see docs/accuracy.md.
RECOMMENDED_STEPS_PER_CONTACT = 50


def min_meff(mass: np.ndarray, has_wall: bool) -> float:
    """Smallest effective mass (g) of a contact: the two lightest grains, or the lightest grain
    against a wall (m_eff = m_i); ∞ for one grain without walls."""
    if len(mass) >= 2:
        m = np.partition(mass, 1)[:2]
        meff = m[0] * m[1] / (m[0] + m[1])
    else:
        meff = float("inf")
    if has_wall:
        meff = min(meff, float(mass.min()))
    return float(meff)


#: Overlap (fraction of the smallest radius) at which a Hertz contact's stiffness is taken for
#: the dt bound: impacts in the paper's drums stay below a few per cent of the radius, so 10 %
#: leaves a margin; F_N ∝ ξ^{3/2} stiffens with the overlap, so the bound is a sizing, not exact.
HERTZ_OVERLAP = 0.1
#: 1 + m R²/I: a tangential spring at the contact point acts on the relative sliding of the
#: surfaces, which both translation and rotation carry (disc I = mR²/2, sphere I = 2mR²/5).
ROLL_FACTOR = {"disc": 3.0, "sphere": 3.5}


def linear_stiffness(contact: ContactSection, r_min: float) -> float:
    """The stiffest normal spring of a contact (g/s²): Y, or for Hertz dF_N/dξ =
    (3/2) k_n √(R_eff ξ) at ξ = :data:`HERTZ_OVERLAP` · R_min with R_eff = R_min/2."""
    if contact.hertz:
        xi = HERTZ_OVERLAP * r_min
        return 1.5 * contact.stiffness * math.sqrt(0.5 * r_min * xi)
    return contact.stiffness


def contact_time(contact: ContactSection, meff: float, r_min: float) -> float:
    """Duration of a head-on contact (s) for effective mass ``meff`` (g): π/√(ω₀² − (γ_N/2)²)
    (Hertz: of the linear spring :func:`linear_stiffness` at the sizing overlap, smallest
    radius ``r_min`` cm)."""
    w0sq = linear_stiffness(contact, r_min) / meff
    beta = 0.5 * contact.gamma_n
    if w0sq <= beta * beta:
        return float("inf")  # overdamped: the dashpot, not the spring, sets the time scale
    return math.pi / math.sqrt(w0sq - beta * beta)


def _pair_dt(contact: ContactSection, integrator: IntegratorSection, meff: float,
             r_min: float, roll: float) -> tuple[float, float]:
    """(bound on dt, recommended dt) in s of one contact: law ``contact``, effective mass
    ``meff`` g, smallest radius ``r_min`` cm, roll factor ``roll`` (:data:`ROLL_FACTOR`)."""
    if not math.isfinite(meff):
        return float("inf"), float("inf")
    k = linear_stiffness(contact, r_min)
    if contact.history and contact.tangential:
        kt = contact.kt * (k / contact.stiffness)  # Hertz scales k_t like k_n
        k = max(k, roll * kt)
    w0 = math.sqrt(k / meff)
    limit = STABILITY_LIMIT[integrator.scheme]
    tc = contact_time(contact, meff, r_min)
    recommended = tc / RECOMMENDED_STEPS_PER_CONTACT if math.isfinite(tc) else limit / w0 / 5
    return limit / w0, recommended


def max_stable_dt(contact: ContactSection, integrator: IntegratorSection, mass: np.ndarray,
                  has_wall: bool, r_min: float, mass_model: str) -> tuple[float, float]:
    """(bound on dt, recommended dt) from the stiffest contact, in s: the normal spring and,
    for the history laws, the tangential one (ω_t² = (1 + mR²/I) k_t / m_eff)."""
    return _pair_dt(contact, integrator, min_meff(mass, has_wall), r_min,
                    ROLL_FACTOR[mass_model])


def check_dt(contact: ContactSection, integrator: IntegratorSection, mass: np.ndarray,
             has_wall: bool, where: str | None, r_min: float, mass_model: str) -> None:
    """Refuse a dt beyond the stability bound with one line naming a safe dt."""
    bound, rec = max_stable_dt(contact, integrator, mass, has_wall, r_min, mass_model)
    tc = contact_time(contact, min_meff(mass, has_wall), r_min)
    _refuse(integrator, bound, rec, tc, "", where)


def _refuse(integrator: IntegratorSection, bound: float, rec: float, tc: float, pair: str,
            where: str | None) -> None:
    dt = integrator.dt
    if dt > bound:
        scheme = integrator.scheme
        raise SceneError(
            "integrator.dt",
            f"{dt:g} s exceeds the {scheme} stability bound "
            f"{bound:.3g} s (ω₀Δt ≤ {STABILITY_LIMIT[scheme]} for the stiffest contact{pair}, "
            f"t_c = {tc:.3g} s); use dt = {rec:.2g} s",
            where,
        )


# -- scenes of two or more materials ---------------------------------------------------------
@dataclass(frozen=True)
class PairScale:
    """What sets the time scales of one pair of materials: ``label`` ("ball–ore"), its law,
    the lightest effective mass of the pair (g; ∞ for a species of one grain with itself), the
    smallest radius of the two (cm) and the larger roll factor of their mass models."""

    label: str
    contact: ContactSection
    meff: float
    r_min: float
    roll: float


def material_pairs(config: SceneConfig, mass: np.ndarray, radius: np.ndarray,
                   species_id: np.ndarray) -> list[PairScale]:
    """Every pair of materials that can touch, with species: species × species and, with a
    drum or a wall, species × wall (m_eff = m_i). ``mass``, ``radius``, ``species_id`` (N,)."""
    wall = len(config.species)
    names = config.materials
    groups = [np.flatnonzero(species_id == k) for k in range(wall)]
    out: list[PairScale] = []
    for a in range(wall):
        ma, ra = mass[groups[a]], radius[groups[a]]
        for b in range(a, wall + 1):
            if b == wall:
                if not config.has_boundary:
                    continue
                meff, r_min, models = float(ma.min()), float(ra.min()), (a,)
            elif b == a:
                meff, r_min, models = min_meff(ma, False), float(ra.min()), (a,)
            else:
                m1, m2 = float(ma.min()), float(mass[groups[b]].min())
                meff = m1 * m2 / (m1 + m2)
                r_min, models = min(float(ra.min()), float(radius[groups[b]].min())), (a, b)
            roll = max(ROLL_FACTOR[config.species[k].mass_model] for k in models)
            out.append(PairScale(f"{names[a]}–{names[b]}", config.pair_contact(a, b), meff,
                                 r_min, roll))
    return out


def species_dt_bound(config: SceneConfig, mass: np.ndarray, radius: np.ndarray,
                     species_id: np.ndarray) -> tuple[float, float, PairScale | None]:
    """(bound on dt, recommended dt, the pair that sets the bound) in s: the smallest over
    every pair of materials (:func:`material_pairs`); None when no pair can touch."""
    bound, rec, limiting = float("inf"), float("inf"), None
    for pair in material_pairs(config, mass, radius, species_id):
        b, r = _pair_dt(pair.contact, config.integrator, pair.meff, pair.r_min, pair.roll)
        if b < bound:
            bound, limiting = b, pair
        rec = min(rec, r)
    return bound, rec, limiting


def species_contact_time(config: SceneConfig, mass: np.ndarray, radius: np.ndarray,
                         species_id: np.ndarray) -> float:
    """The shortest contact duration t_c (s) over every pair of materials."""
    return min((contact_time(p.contact, p.meff, p.r_min)
                for p in material_pairs(config, mass, radius, species_id)
                if math.isfinite(p.meff)), default=float("inf"))


def check_scene_dt(config: SceneConfig, mass: np.ndarray, radius: np.ndarray,
                   species_id: np.ndarray, where: str | None) -> None:
    """Refuse a dt beyond the stability bound of a scene's grains (one line, a safe dt); with
    species the stiffest pair of materials is named."""
    if not config.species:
        check_dt(config.contact, config.integrator, mass, config.has_boundary, where,
                 float(radius.min()), config.grains.mass_model)
        return
    bound, rec, pair = species_dt_bound(config, mass, radius, species_id)
    if pair is not None:
        tc = contact_time(pair.contact, pair.meff, pair.r_min)
        _refuse(config.integrator, bound, rec, tc, f" ({pair.label})", where)
