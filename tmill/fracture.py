"""Fracture laws of brittle grains (numpy only): Weibull stress breakage and log-normal impact
breakage with Tavares–King damage.

The analysis (:mod:`tmill.analysis.breakage`) turns them into *expected* rates of a recorded run;
the engine's ``[breakage]`` (:class:`tmill.scene.model.BreakageSection`) breaks grains with them
while the mill turns. docs/comminution.md gives formulas and sources.

- **Stress** (:class:`WeibullStress`): a grain of radius R under pressure P_i (the paper's
  P_i = Σ_j F^N_ij, dyn) carries the nominal stress σ = P_i/(2 R t) (dyn/cm²; t = 1 cm, the discs'
  thickness, so numerically the force per unit length of the diameter, dyn/cm) and has the
  hazard h = (1/τ)(R/R₀)^d (σ/σ₀)^m (1/s): survival S = exp(−∫h dt) (Weibull 1951).
- **Impact** (:class:`ImpactFracture`): an impact gives a grain a specific energy e (erg/g);
  it breaks with probability F(e) = ½[1 + erf(ln(e/E₅₀)/(σ√2))], the log-normal distribution
  of fracture energies with the size-dependent median E₅₀ = E_∞[1 + (d₀/d)^φ] (Tavares & King 1998).
  Sub-critical impacts may weaken the grain (:func:`damage`, Tavares & King 2002):
  E_n = E_{n−1}(1 − D_n), D_n = [2γ/(2γ − 5D_n + 5) · e_n/E_{n−1}]^{2γ/5}.

cgs units: cm, s, g, dyn, erg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "E50_REF", "ENERGIES", "P_REF", "R_REF", "SPLITS", "DamageHistory", "ImpactFracture",
    "WeibullStress", "damage", "damage_sequence", "fracture_energy_at_force",
]


#: The pressure scale of the defaults (dyn): the paper's "high pressure" of its figs. 4–6.
P_REF = 3000.0
#: Reference radius of the defaults (cm): the middle of the paper's radii [0.05, 0.11] cm.
R_REF = 0.08


@dataclass(frozen=True)
class WeibullStress:
    """Weibull stress breakage, h = (1/τ)(R/R₀)^d (σ/σ₀)^m with σ = max(P_i, 0)/(2 R t).

    ``sigma0`` (dyn/cm²): 18 750 = P_REF/(2 R₀ t), so that a grain of R₀ at the paper's
    "high" pressure 3000 dyn is at the scale stress (the paper's chain threshold is 1000 dyn);
    ``modulus`` m = 5: the Weibull modulus, an assumption inside the range of a few to about 10
    usually quoted for brittle mineral and rock particles (McDowell & Amon 2000, Soils Found.
    40(5):133, apply Weibull statistics to crushing grains); ``r0`` R₀ = 0.08 cm; ``dim``
    d = 2: the stressed volume of a disc of unit thickness ∝ R²; ``tau`` τ = 1.8e-4 s: the
    paper's contact duration of two grains of R₀ (π/√(Y/m_eff − γ_N²/4) with Y = 8e6 g/s²,
    γ_N = 800 1/s, ρ = 2.5 g/cm³), so that a grain held at σ for one contact has Weibull's
    static survival exp[−(R/R₀)^d (σ/σ₀)^m]; every stress rate is ∝ 1/τ. ``thickness``
    t = 1 cm.
    """

    sigma0: float = P_REF / (2.0 * R_REF)
    modulus: float = 5.0
    r0: float = R_REF
    dim: float = 2.0
    tau: float = 1.8e-4
    thickness: float = 1.0

    def stress(self, pressure: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """σ (dyn/cm²) of ``pressure`` (…, N) dyn on grains of ``radius`` (N,) cm."""
        p = np.maximum(np.asarray(pressure, dtype=np.float64), 0.0)
        return p / (2.0 * np.asarray(radius, dtype=np.float64) * self.thickness)

    def hazard(self, pressure: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """h (1/s), the shape of ``pressure`` (…, N) dyn; ``radius`` (N,) cm."""
        r = np.asarray(radius, dtype=np.float64)
        size = (r / self.r0) ** self.dim
        return size * (self.stress(pressure, r) / self.sigma0) ** self.modulus / self.tau


def fracture_energy_at_force(force: float, contact_stiffness: float, mass: float) -> float:
    """Specific energy (erg/g) a grain of ``mass`` (g) stores when a linear contact of
    ``contact_stiffness`` Y (dyn/cm) between two equal grains reaches ``force`` (dyn): each grain
    is half of the contact's spring (stiffness 2Y), so it holds F²/(2·2Y), per gram."""
    return force * force / (4.0 * contact_stiffness * mass)


#: The default median at d₀: fracture_energy_at_force(P_REF, 8e6, 2.5 π R_REF²) ≈ 5.6 erg/g.
E50_REF = fracture_energy_at_force(P_REF, 8.0e6, 2.5 * math.pi * R_REF**2)

ENERGIES = ("impact", "dissipated")
SPLITS = ("compliance", "kinetic")


@dataclass(frozen=True)
class ImpactFracture:
    """Impact breakage: log-normal specific fracture energy (Tavares & King 1998).

    Median E₅₀(d) = ``e_inf`` [1 + (``d0``/d)^``phi``] (erg/g, d = 2R cm), ``sigma_ln`` the
    standard deviation of ln E. Defaults: d₀ = 2R₀ = 0.16 cm and φ = 1.5 (assumed: the form, not
    the numbers, is Tavares & King's), E_∞ = E50_REF/2 ≈ 2.8 erg/g so that E₅₀(d₀) = E50_REF, the
    energy a grain of R₀ stores at the stress scale's force P_REF in the paper's contact
    (Y = 8e6 g/s²): stress and impact criteria then sit at the same load. Real ores are far
    stronger (of order 10 J/kg = 10⁵ erg/g or more for mm particles) and would almost never
    break in this soft 2D model. σ_ln = 0.7 (assumption, inside the 0.5–1.0 usually quoted for
    log-normal fracture-energy fits).

    ``energy``: ``"impact"`` (default) ½ m_eff v_n², the stressing energy of an impact test, or
    ``"dissipated"`` e_n + e_t; ``split`` of it between two grains: ``"compliance"`` (default) in
    proportion to each grain's compliance (Tavares 2017, KONA 34:106; the EDEM UFRJ model) —
    equal halves in this one-material model, all of it to the grain at a (rigid) wall — or
    ``"kinetic"``, each grain's centre-of-mass-frame kinetic share m_j/(m_i + m_j).
    ``damage``: accumulate damage (Tavares & King 2002, Powder Technol. 123:138) with the
    coefficient ``gamma`` γ = 5 (assumed, not fitted to a material). Off by default:
    the expected rate is then exact and seed-free, while damage makes the rates depend on the
    grains' unknown history before the window and needs a Monte Carlo.
    """

    e_inf: float = E50_REF / 2.0
    d0: float = 2.0 * R_REF
    phi: float = 1.5
    sigma_ln: float = 0.7
    energy: str = "impact"
    split: str = "compliance"
    damage: bool = False
    gamma: float = 5.0

    def __post_init__(self) -> None:
        if self.energy not in ENERGIES:
            raise ValueError(f"energy must be one of {ENERGIES}, got {self.energy!r}")
        if self.split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {self.split!r}")

    def median(self, diameter: np.ndarray) -> np.ndarray:
        """E₅₀ (erg/g) of grains of ``diameter`` (cm)."""
        d = np.asarray(diameter, dtype=np.float64)
        return self.e_inf * (1.0 + (self.d0 / d) ** self.phi)

    def probability(self, specific_energy: np.ndarray, diameter: np.ndarray) -> np.ndarray:
        """F(e): probability that a specific energy ``specific_energy`` (erg/g) breaks a fresh grain
        of ``diameter`` (cm); 0 for e ≤ 0."""
        e = np.asarray(specific_energy, dtype=np.float64)
        med = self.median(diameter)
        with np.errstate(divide="ignore"):
            z = np.log(np.maximum(e, 0.0) / med) / (self.sigma_ln * math.sqrt(2.0))
        return 0.5 * (1.0 + np.vectorize(math.erf, otypes=[float])(z))


def damage(ratio: np.ndarray, gamma: float) -> np.ndarray:
    """Damage D of one impact (Tavares & King 2002): the root in [0, 1] of
    D = [2γ/(2γ − 5D + 5) · r]^{2γ/5}, r = e/E_frac (the impact's specific energy over the grain's
    present fracture energy). Unique there for r < 1 (D → 1 as r → 1); r ≥ 1 (breakage) gives 1.
    Vectorised bisection to double precision."""
    r = np.atleast_1d(np.asarray(ratio, dtype=np.float64))
    lo, hi = np.zeros_like(r), np.ones_like(r)
    p = 2.0 * gamma / 5.0
    rc = np.clip(r, 0.0, 1.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        f = mid - (2.0 * gamma / (2.0 * gamma - 5.0 * mid + 5.0) * rc) ** p
        lo, hi = np.where(f < 0.0, mid, lo), np.where(f < 0.0, hi, mid)
    return np.where(r >= 1.0, 1.0, np.where(r <= 0.0, 0.0, 0.5 * (lo + hi)))


@dataclass(frozen=True)
class DamageHistory:
    """One grain's impacts: ``fracture_energy`` (n+1,) erg/g before each impact and after the
    last one (0 once broken); ``damage`` (n,) D of each (1 at the breaking impact);
    ``broken_at``: the index of the impact that broke it (e_n ≥ E_{n−1}), or None. Impacts after
    the break are ignored."""

    fracture_energy: np.ndarray
    damage: np.ndarray
    broken_at: int | None


def damage_sequence(e_frac: float, energies: np.ndarray, gamma: float) -> DamageHistory:
    """Apply the specific impact energies ``energies`` (n,) erg/g in order to a grain of
    fracture energy ``e_frac`` (erg/g): E_n = E_{n−1}(1 − D_n) until one reaches E_{n−1}."""
    ef, ds = [float(e_frac)], []
    for k, e in enumerate(np.asarray(energies, dtype=np.float64)):
        if e >= ef[-1]:
            ds.append(1.0)
            ef.append(0.0)
            return DamageHistory(np.array(ef), np.array(ds), k)
        d = float(damage(e / ef[-1], gamma)[0])
        ds.append(d)
        ef.append(ef[-1] * (1.0 - d))
    return DamageHistory(np.array(ef), np.array(ds), None)
