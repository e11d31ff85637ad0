"""Breakage rates from recorded runs: Weibull stress breakage and log-normal impact breakage.

The grains of the simulation never break; these are *expected* rates of a brittle material with the
grains' sizes and the loads the run recorded (docs/comminution.md gives formulas and sources).

- **Stress** (:class:`WeibullStress`): a grain of radius R under pressure P_i (the paper's
  P_i = Σ_j F^N_ij, dyn) carries the nominal stress σ = P_i/(2 R t) (dyn/cm²; t = 1 cm, the discs'
  thickness, so numerically the force per unit length of the diameter, dyn/cm) and has the
  hazard h = (1/τ)(R/R₀)^d (σ/σ₀)^m (1/s): survival S = exp(−∫h dt) (Weibull 1951). Per frame the
  expected breakage rate is Σ_i h_i, split by force-chain membership.
- **Impact** (:class:`ImpactFracture`): each collision gives each grain a specific energy e (erg/g);
  the grain breaks with probability F(e) = ½[1 + erf(ln(e/E₅₀)/(σ√2))], the log-normal distribution
  of fracture energies with the size-dependent median E₅₀ = E_∞[1 + (d₀/d)^φ] (Tavares & King 1998).
  Optionally, sub-critical impacts weaken the grain (Tavares & King 2002 damage model):
  E_n = E_{n−1}(1 − D_n), D_n = [2γ/(2γ − 5D_n + 5) · e_n/E_{n−1}]^{2γ/5}.

The laws (:class:`WeibullStress`, :class:`ImpactFracture`, :func:`damage`, the reference
constants) live in :mod:`tmill.fracture`, below the engine, and are re-exported here.

numpy only (the maps reuse :class:`tmill.analysis.maps.PressureMaps`). cgs units: cm, s, g, dyn,
erg; rates in breakage events per second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tmill.analysis.collisions import impact_energy
from tmill.analysis.maps import PressureMaps
from tmill.fracture import E50_REF as E50_REF
from tmill.fracture import ENERGIES as ENERGIES
from tmill.fracture import P_REF as P_REF
from tmill.fracture import R_REF as R_REF
from tmill.fracture import SPLITS as SPLITS
from tmill.fracture import (
    DamageHistory,
    ImpactFracture,
    WeibullStress,
    damage,
    damage_sequence,
    fracture_energy_at_force,
)
from tmill.frame import Collisions

__all__ = [
    "BreakageRates", "DamageHistory", "HazardMaps", "ImpactFracture", "ImpactRates", "Incidences",
    "StressRates", "WeibullStress", "breakage_rates", "damage", "damage_sequence",
    "fracture_energy_at_force", "hazard_maps", "impact_incidences", "impact_rates",
    "nearest_frame_membership", "sample_breakage", "stress_rates", "survival",
]

def survival(hazard: np.ndarray, frame_interval: float) -> np.ndarray:
    """(F, N) survival after each frame, exp(−Σ_{f' ≤ f} h_f' Δt): frame f's hazard (F, N) 1/s
    held over the interval ``frame_interval`` Δt (s) that follows it (rectangle rule)."""
    return np.exp(-np.cumsum(np.asarray(hazard, dtype=np.float64), axis=0) * frame_interval)


def sample_breakage(hazard: np.ndarray, frame_interval: float,
                    rng: np.random.Generator) -> np.ndarray:
    """(N,) int: the frame in whose interval each grain breaks, −1 if it survives the window.

    A Monte Carlo of the same process as :func:`survival`: in frame f a surviving grain breaks
    with probability 1 − exp(−h_f Δt); ``hazard`` (F, N) 1/s, ``frame_interval`` Δt (s).
    """
    h = np.asarray(hazard, dtype=np.float64)
    broken = rng.random(h.shape) < -np.expm1(-h * frame_interval)
    return np.where(broken.any(axis=0), np.argmax(broken, axis=0), -1)


@dataclass(frozen=True)
class StressRates:
    """Expected stress-breakage rates over F frames (breakage events per second).

    Per frame (F,): ``frame_total``, ``frame_chain``, ``frame_nonchain`` = Σ_i h_i over all
    grains, over the chain members, over the others; their frame means ``total``, ``chain``,
    ``nonchain``; ``per_grain`` (N,) each grain's time-averaged hazard (1/s).
    """

    frame_total: np.ndarray
    frame_chain: np.ndarray
    frame_nonchain: np.ndarray
    total: float
    chain: float
    nonchain: float
    per_grain: np.ndarray


def stress_rates(model: WeibullStress, pressure: np.ndarray, radius: np.ndarray,
                 in_chain: np.ndarray) -> StressRates:
    """Stress-breakage rates of frames ``pressure`` (F, N) dyn, ``radius`` (N,) cm, ``in_chain``
    (F, N) bool (force-chain membership per frame, as labelled by the caller). Frames are taken as
    equally spaced, so frame means are time means."""
    h = np.atleast_2d(model.hazard(pressure, radius))
    chain = np.atleast_2d(np.asarray(in_chain, dtype=bool))
    if chain.shape != h.shape:
        raise ValueError(f"in_chain {chain.shape} must match pressure {h.shape}")
    on = np.where(chain, h, 0.0).sum(axis=1)
    off = np.where(chain, 0.0, h).sum(axis=1)
    tot = on + off
    return StressRates(frame_total=tot, frame_chain=on, frame_nonchain=off,
                       total=float(tot.mean()), chain=float(on.mean()),
                       nonchain=float(off.mean()), per_grain=h.mean(axis=0))


@dataclass(frozen=True)
class HazardMaps:
    """Time-averaged lab-frame hazard maps, (bins, bins) each, indexed [iy, ix] like
    :class:`~tmill.analysis.maps.PressureMaps` (same grid and cell rule).

    ``mean_hazard_chain`` / ``_nonchain`` (1/s): mean h over the grain-frames of that kind in the
    cell (NaN where none); ``rate_density_chain`` / ``_nonchain`` (1/(s cm²)): expected breakage
    events per second per cm² (Σ h per frame / cell area); ``centres`` (bins,) cm; ``extent``.
    """

    centres: np.ndarray
    extent: tuple[float, float, float, float]
    mean_hazard_chain: np.ndarray
    mean_hazard_nonchain: np.ndarray
    rate_density_chain: np.ndarray
    rate_density_nonchain: np.ndarray


def hazard_maps(model: WeibullStress, position: np.ndarray, pressure: np.ndarray,
                radius: np.ndarray, in_chain: np.ndarray, half_width: float,
                bins: int = 40) -> HazardMaps:
    """Lab-frame maps of the stress hazard: ``position`` (F, N, 2) cm, ``pressure`` (F, N) dyn,
    ``radius`` (N,) cm, ``in_chain`` (F, N) bool; the grid of :class:`PressureMaps` over
    [−half_width, half_width]² cm (D/2 for a drum), fed h_i in place of P_i."""
    maps = PressureMaps(half_width, bins, high=math.inf)
    h = np.atleast_2d(model.hazard(pressure, radius))
    for pos, hf, ch in zip(np.asarray(position), h, np.atleast_2d(in_chain), strict=True):
        maps.add(pos, hf, ch)
    with np.errstate(invalid="ignore"):
        dens_c = np.nan_to_num(maps.mean_pressure_chain) * maps.occupancy_chain
        dens_n = np.nan_to_num(maps.mean_pressure_nonchain) * maps.occupancy_nonchain
    return HazardMaps(centres=maps.centres, extent=maps.extent,
                      mean_hazard_chain=maps.mean_pressure_chain,
                      mean_hazard_nonchain=maps.mean_pressure_nonchain,
                      rate_density_chain=dens_c / maps.cell_area,
                      rate_density_nonchain=dens_n / maps.cell_area)


@dataclass(frozen=True)
class Incidences:
    """Each collision seen by each grain in it, (K,) each (K = E + grain–grain events): ``grain``;
    ``event`` (its row in the collisions); ``side`` 0 for grain i, 1 for grain j; ``wall`` (the
    partner is a boundary); ``specific_energy`` (erg/g) the grain's share over its mass;
    ``diameter`` (cm); ``probability`` F(e) of breaking a fresh grain."""

    grain: np.ndarray
    event: np.ndarray
    side: np.ndarray
    wall: np.ndarray
    specific_energy: np.ndarray
    diameter: np.ndarray
    probability: np.ndarray


def impact_incidences(events: Collisions, mass: np.ndarray, radius: np.ndarray,
                      model: ImpactFracture) -> Incidences:
    """The per-grain view of ``events``; ``mass`` (N,) g, ``radius`` (N,) cm."""
    m = np.asarray(mass, dtype=np.float64)
    energy = impact_energy(events, m) if model.energy == "impact" else events.dissipated
    wall = np.asarray(events.with_wall)
    jj = np.maximum(events.j, 0)
    mi, mj = m[events.i], m[jj]
    if model.split == "compliance":
        share_i = np.where(wall, 1.0, 0.5)
    else:
        share_i = np.where(wall, 1.0, mj / (mi + mj))
    gg = np.nonzero(~wall)[0]
    grain = np.concatenate([events.i, events.j[gg]]).astype(np.int64)
    event = np.concatenate([np.arange(len(events)), gg])
    side = np.concatenate([np.zeros(len(events), np.int8), np.ones(gg.size, np.int8)])
    e = np.concatenate([share_i * energy, (1.0 - share_i[gg]) * energy[gg]]) / m[grain]
    diameter = 2.0 * np.asarray(radius, dtype=np.float64)[grain]
    return Incidences(grain=grain, event=event, side=side, wall=wall[event], specific_energy=e,
                      diameter=diameter, probability=model.probability(e, diameter))


def nearest_frame_membership(events: Collisions, frame_steps: np.ndarray,
                             in_chain: np.ndarray) -> np.ndarray:
    """(E, 2) bool: whether grain i (column 0) and grain j (column 1; False at a wall) were chain
    members in the frame nearest to the event's first touch; ``frame_steps`` (F,) int increasing,
    ``in_chain`` (F, N) bool. Ties go to the earlier frame."""
    steps = np.asarray(frame_steps, dtype=np.int64)
    last = len(steps) - 1
    after = np.clip(np.searchsorted(steps, events.start), 0, last)  # first frame at or after
    before = np.clip(after - 1, 0, last)
    nearer_before = np.abs(events.start - steps[before]) <= np.abs(steps[after] - events.start)
    f = np.where(nearer_before, before, after)
    chain = np.asarray(in_chain, dtype=bool)
    ci = chain[f, events.i]
    cj = np.where(events.j >= 0, chain[f, np.maximum(events.j, 0)], False)
    return np.stack([ci, cj], axis=1)


def _realised_breakage(inc: Incidences, start: np.ndarray, radius: np.ndarray,
                       model: ImpactFracture, rng: np.random.Generator) -> np.ndarray:
    """(K,) bool: one damage realisation. Each grain draws a log-normal fracture energy, takes
    its impacts in time order (first touch, then event row), breaks when e ≥ E_frac (a fresh grain
    of the same size, with a new draw, takes its place) and is otherwise weakened by D."""
    order = np.lexsort((inc.event, start[inc.event], inc.grain))
    g_sorted = inc.grain[order]
    rank = np.arange(order.size) - np.searchsorted(g_sorted, g_sorted, side="left")
    by_rank = order[np.argsort(rank, kind="stable")]
    bounds = np.concatenate([[0], np.cumsum(np.bincount(rank, minlength=1))])
    med = model.median(2.0 * np.asarray(radius, dtype=np.float64))
    e_frac = med * np.exp(model.sigma_ln * rng.standard_normal(med.size))
    broken = np.zeros(order.size, dtype=bool)
    for r in range(len(bounds) - 1):
        idx = by_rank[bounds[r]:bounds[r + 1]]
        g, e = inc.grain[idx], inc.specific_energy[idx]
        br = e >= e_frac[g]
        broken[idx] = br
        gb, gk = g[br], g[~br]
        e_frac[gk] *= 1.0 - damage(e[~br] / e_frac[gk], model.gamma)
        e_frac[gb] = med[gb] * np.exp(model.sigma_ln * rng.standard_normal(gb.size))
    return broken


@dataclass(frozen=True)
class ImpactRates:
    """Impact-breakage rates over a window (breakage events per second): ``total``;
    ``grain_grain``, ``grain_wall`` by the partner; ``chain``, ``nonchain`` by the broken grain's
    membership (NaN without membership); ``per_grain`` (N,) 1/s; ``expected`` (K,) the breakage
    expectation of each incidence (F(e), or the realised fraction with damage)."""

    total: float
    grain_grain: float
    grain_wall: float
    chain: float
    nonchain: float
    per_grain: np.ndarray
    expected: np.ndarray


def impact_rates(events: Collisions, mass: np.ndarray, radius: np.ndarray, duration_s: float,
                 model: ImpactFracture | None = None, in_chain: np.ndarray | None = None,
                 rng: np.random.Generator | None = None, realisations: int = 16) -> ImpactRates:
    """Expected impact-breakage rates of ``events`` over ``duration_s`` (s).

    ``mass`` (N,) g, ``radius`` (N,) cm; ``in_chain``: (E,) bool (the event's grains) or (E, 2)
    (grain i, grain j), e.g. :func:`nearest_frame_membership`. Without damage each incidence counts
    F(e); with ``model.damage`` the mean over ``realisations`` Monte Carlo histories drawn with
    ``rng`` (required, seeded by the caller).
    """
    model = model or ImpactFracture()
    inc = impact_incidences(events, mass, radius, model)
    n = int(np.asarray(mass).shape[0])
    if model.damage:
        if rng is None:
            raise ValueError("damage accumulation needs a seeded numpy Generator (rng)")
        hits = sum(_realised_breakage(inc, events.start, radius, model, rng).astype(np.float64)
                   for _ in range(realisations))
        expected = np.asarray(hits, dtype=np.float64) / realisations
    else:
        expected = inc.probability
    chain_rate = nonchain_rate = float("nan")
    if in_chain is not None:
        c = np.asarray(in_chain, dtype=bool)
        c = np.stack([c, c], axis=1) if c.ndim == 1 else c
        member = c[inc.event, inc.side]
        chain_rate = float(expected[member].sum()) / duration_s
        nonchain_rate = float(expected[~member].sum()) / duration_s
    return ImpactRates(
        total=float(expected.sum()) / duration_s,
        grain_grain=float(expected[~inc.wall].sum()) / duration_s,
        grain_wall=float(expected[inc.wall].sum()) / duration_s,
        chain=chain_rate, nonchain=nonchain_rate,
        per_grain=np.bincount(inc.grain, expected, minlength=n) / duration_s,
        expected=expected,
    )


@dataclass(frozen=True)
class BreakageRates:
    """Stress and impact breakage together (events/s over the window): ``total`` = ``stress`` +
    ``impact``; ``stress_chain`` / ``stress_nonchain``; ``impact_chain`` / ``impact_nonchain``;
    ``impact_grain_grain`` / ``impact_grain_wall``; per grain (N,) 1/s for maps:
    ``per_grain_stress``, ``per_grain_impact``, ``per_grain_total``."""

    total: float
    stress: float
    impact: float
    stress_chain: float
    stress_nonchain: float
    impact_chain: float
    impact_nonchain: float
    impact_grain_grain: float
    impact_grain_wall: float
    per_grain_stress: np.ndarray
    per_grain_impact: np.ndarray
    per_grain_total: np.ndarray


def breakage_rates(stress: StressRates, impact: ImpactRates) -> BreakageRates:
    """Combine the two mechanisms, computed over the same window and grains."""
    return BreakageRates(
        total=stress.total + impact.total, stress=stress.total, impact=impact.total,
        stress_chain=stress.chain, stress_nonchain=stress.nonchain,
        impact_chain=impact.chain, impact_nonchain=impact.nonchain,
        impact_grain_grain=impact.grain_grain, impact_grain_wall=impact.grain_wall,
        per_grain_stress=stress.per_grain, per_grain_impact=impact.per_grain,
        per_grain_total=stress.per_grain + impact.per_grain,
    )
