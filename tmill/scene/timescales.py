"""Time scales of a scene's contacts: contact duration, stability bound on dt, recommended dt.

Shared by the scene check (a dt beyond the bound is refused), the guards (a blown-up run names a
safe dt) and the exact references. Two limits per contact: the stiffest spring (ω₀Δt, see
:data:`STABILITY_LIMIT`) and the fastest velocity-proportional force — the dashpots and the
viscous branch of friction, which relax a velocity at a rate λ (λΔt, see :data:`DECAY_LIMIT`).
Units: s, g, g/s².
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
#: Largest λΔt for a force proportional to a velocity, dv/dt = −λv (a dashpot; friction's
#: viscous branch), with no spring on that velocity: each scheme's real-axis stability bound,
#: found by applying its own update (integrators.py) to a decaying mode as a linear map of the
#: Nordsieck values and asking where a root of the amplification polynomial leaves the unit
#: circle (docs/model.md, "The time-step check"). Gear5: the root −1 at λΔt = 90/551 = 0.1633 (the
#: same for every c₀: the position does not feed back into a force on velocity alone); velocity
#: Verlet: the half-step velocity is multiplied by 1 − λΔt per step, so 2.
DECAY_LIMIT = {"gear5": 90.0 / 551.0, "verlet": 2.0}
#: The same bound for a dashpot beside a spring (the normal force; the history laws' tangential
#: spring) at the largest ω₀Δt the scene allows (:data:`STABILITY_LIMIT`): the spring shrinks
#: it, to 0.1425 for Gear5 with c₀ = 3/20 (0.1403 with 3/16) at ω₀Δt = 0.30, and for Verlet to
#: 2 − (ω₀Δt)²/2 = 0.875 at 1.5 (exact), measured the same way.
SPRING_DECAY_LIMIT = {"gear5": 0.14, "verlet": 0.875}
#: The recommended dt keeps the fastest rate at this fraction of its bound.
RATE_MARGIN = 0.5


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
    (Hertz: of the linear spring :func:`linear_stiffness` and the dashpot √(ξR_eff)·γ_N at the
    sizing overlap, smallest radius ``r_min`` cm; Hertz's γ_N is per cm)."""
    w0sq = linear_stiffness(contact, r_min) / meff
    beta = 0.5 * contact.gamma_n * hertz_scale(contact, r_min)
    if w0sq <= beta * beta:
        return float("inf")  # overdamped: the dashpot, not the spring, sets the time scale
    return math.pi / math.sqrt(w0sq - beta * beta)


def hertz_scale(contact: ContactSection, r_min: float) -> float:
    """The factor s = √(ξ R_eff) by which Hertz scales springs and dashpots (cm), at the sizing
    overlap ξ = :data:`HERTZ_OVERLAP` · R_min, R_eff = R_min/2; 1 for a Hookean law."""
    return math.sqrt(0.5 * r_min * HERTZ_OVERLAP * r_min) if contact.hertz else 1.0


@dataclass(frozen=True)
class Rate:
    """A velocity-proportional force of a contact: what it is (``name``, as the refusal names
    it), its relaxation rate λ (1/s) and its bound on λΔt (:data:`DECAY_LIMIT` or, beside a
    spring, :data:`SPRING_DECAY_LIMIT`)."""

    name: str
    rate: float
    limit: float


def damping_rates(contact: ContactSection, scheme: str, r_min: float, roll: float) -> list[Rate]:
    """The rates at which a contact's dashpots relax the relative velocity of its two surfaces.

    Normal: F_N ∋ −m_eff γ_N v_n gives dv_n/dt = −γ_N v_n (m_eff (1/m_i + 1/m_j) = 1, and 1
    against a wall, m_eff = m_i). Tangential: −m_eff γ_T g_t acts on translation and rotation
    both, dg_t/dt = −γ_T m_eff (1/m_i + 1/m_j)(1 + mR²/I) g_t, λ = ``roll`` · γ_T (3γ_T for two
    discs). Hertz scales both by :func:`hertz_scale`. ``r_min`` cm, ``roll``
    :data:`ROLL_FACTOR`."""
    s = hertz_scale(contact, r_min)
    h = "√(ξR_eff)·" if contact.hertz else ""
    out = [Rate(f"the normal dashpot rate {h}γ_N", s * contact.gamma_n,
                SPRING_DECAY_LIMIT[scheme])]
    if contact.tangential and contact.gamma_t > 0.0:
        spring = contact.history and contact.kt > 0.0
        what = "tangential dashpot" if contact.history else "friction"
        limit = (SPRING_DECAY_LIMIT if spring else DECAY_LIMIT)[scheme]
        out.append(Rate(f"the {what} rate λ = {roll:g}{h}γ_T", roll * s * contact.gamma_t,
                        limit))
    return out


@dataclass(frozen=True)
class DtLimit:
    """The bound on dt of one contact (s), the recommended dt (s), the contact time t_c (s), and
    the :class:`Rate` that sets the bound (None: the stiffest spring sets it)."""

    bound: float
    recommended: float
    contact_time: float
    rate: Rate | None = None


def _pair_dt(contact: ContactSection, integrator: IntegratorSection, meff: float,
             r_min: float, roll: float) -> DtLimit:
    """The :class:`DtLimit` of one contact: law ``contact``, effective mass ``meff`` g, smallest
    radius ``r_min`` cm, roll factor ``roll`` (:data:`ROLL_FACTOR`)."""
    if not math.isfinite(meff):
        return DtLimit(float("inf"), float("inf"), float("inf"))
    k = linear_stiffness(contact, r_min)
    if contact.history and contact.tangential:
        kt = contact.kt * (k / contact.stiffness)  # Hertz scales k_t like k_n
        k = max(k, roll * kt)
    w0 = math.sqrt(k / meff)
    limit = STABILITY_LIMIT[integrator.scheme]
    tc = contact_time(contact, meff, r_min)
    bound = limit / w0
    recommended = tc / RECOMMENDED_STEPS_PER_CONTACT if math.isfinite(tc) else bound / 5
    out = DtLimit(bound, recommended, tc)
    for r in damping_rates(contact, integrator.scheme, r_min, roll):
        if r.rate > 0.0 and r.limit / r.rate < out.bound:
            out = DtLimit(r.limit / r.rate, out.recommended, tc, r)
    rec = min(out.recommended, RATE_MARGIN * out.bound) if out.rate else out.recommended
    return DtLimit(out.bound, rec, tc, out.rate)


def max_stable_dt(contact: ContactSection, integrator: IntegratorSection, mass: np.ndarray,
                  has_wall: bool, r_min: float, mass_model: str) -> tuple[float, float]:
    """(bound on dt, recommended dt) from the stiffest contact, in s: the normal spring and,
    for the history laws, the tangential one (ω_t² = (1 + mR²/I) k_t / m_eff), and the fastest
    dashpot or friction rate (:func:`damping_rates`)."""
    lim = _pair_dt(contact, integrator, min_meff(mass, has_wall), r_min, ROLL_FACTOR[mass_model])
    return lim.bound, lim.recommended


def check_dt(contact: ContactSection, integrator: IntegratorSection, mass: np.ndarray,
             has_wall: bool, where: str | None, r_min: float, mass_model: str,
             label: str = "") -> None:
    """Refuse a dt beyond the stability bound with one line naming a safe dt; ``label`` says
    whose contact it is (e.g. " (pieces of …)")."""
    lim = _pair_dt(contact, integrator, min_meff(mass, has_wall), r_min, ROLL_FACTOR[mass_model])
    _refuse(integrator, lim, label, where)


def _floor3(x: float) -> float:
    """``x`` rounded down to three significant digits, so that printing it names a dt that is
    within the bound (rounding to nearest could print one just beyond it)."""
    if not (0.0 < x < float("inf")):
        return x  # 0 from an overflowing rate: printed as it is
    e = math.floor(math.log10(x)) - 2
    return math.floor(x / 10.0**e) * 10.0**e


def _refuse(integrator: IntegratorSection, lim: DtLimit, pair: str, where: str | None) -> None:
    dt, scheme = integrator.dt, integrator.scheme
    if dt <= lim.bound:
        return
    if lim.rate is None:
        why = (f"{lim.bound:.3g} s (ω₀Δt ≤ {STABILITY_LIMIT[scheme]} for the stiffest "
               f"contact{pair}, t_c = {lim.contact_time:.3g} s); use dt = {lim.recommended:.2g} s")
    else:
        r = lim.rate
        why = (f"of {r.name} = {r.rate:.3g} s⁻¹{pair} (λΔt ≤ {r.limit:.3g}): "
               f"use dt ≤ {_floor3(lim.bound):.3g} s")
    raise SceneError("integrator.dt", f"{dt:g} s exceeds the {scheme} stability bound {why}",
                     where)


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
    lim, rec, pair = _species_limit(config, mass, radius, species_id)
    return lim.bound, rec, pair


def _species_limit(config: SceneConfig, mass: np.ndarray, radius: np.ndarray,
                   species_id: np.ndarray) -> tuple[DtLimit, float, PairScale | None]:
    """The :class:`DtLimit` of the pair of materials that bounds dt, the smallest recommended
    dt (s) over all pairs, and that pair (None when no pair can touch)."""
    best, rec, limiting = DtLimit(float("inf"), float("inf"), float("inf")), float("inf"), None
    for pair in material_pairs(config, mass, radius, species_id):
        lim = _pair_dt(pair.contact, config.integrator, pair.meff, pair.r_min, pair.roll)
        if lim.bound < best.bound:
            best, limiting = lim, pair
        rec = min(rec, lim.recommended)
    return best, rec, limiting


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
    lim, rec, pair = _species_limit(config, mass, radius, species_id)
    if pair is not None:
        lim = DtLimit(lim.bound, rec, lim.contact_time, lim.rate)
        _refuse(config.integrator, lim, f" ({pair.label})", where)
