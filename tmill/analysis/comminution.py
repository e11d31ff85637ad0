"""Run-level comminution analysis: breakage rates and collision spectra of one run.

:class:`Comminution` is a compute object (configure, compute, read ``result``) that
:class:`~tmill.analysis.statistics.RunStatistics` drives as one more accumulator, so every frame
is read and its force chains labelled once (docs/comminution.md, "Run-level analysis"):

- **stress** breakage (every run): the Weibull hazard of each grain's P_i in each analysed frame
  (:func:`~tmill.analysis.breakage.stress_rates`), split by the frame's chain membership, and its
  time-averaged maps;
- **impact** breakage and the **collision spectrum** (runs that recorded ``output.collisions``):
  the events whose first touch lies in the measured window, each grain's breakage probability
  (:func:`~tmill.analysis.breakage.impact_rates`), split grain–grain / grain–wall, chain /
  non-chain at the frame nearest to the first touch, and **near-surface** / deep by the contact
  point at first touch against that frame's free surface (:mod:`tmill.analysis.surface`);
- a **sensitivity** grid: the same rates for other Weibull scales σ₀ and moduli m, with the impact
  scale moved with σ₀ as breakage.py's defaults tie them (E₅₀ ∝ σ₀²: both sit at one force).

numpy only; cgs units (cm, s, g, dyn, erg; rates in breakage events per second).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from tmill.analysis.breakage import (
    E50_REF,
    HazardMaps,
    ImpactFracture,
    ImpactRates,
    StressRates,
    WeibullStress,
    hazard_maps,
    impact_incidences,
    impact_rates,
    nearest_frame_membership,
    stress_rates,
)
from tmill.analysis.collisions import (
    CollisionSpectrum,
    LedgerBalance,
    SpectrumOptions,
    collision_mass,
    collision_spectrum,
    impact_energy,
    ledger_balance,
)
from tmill.analysis.surface import SurfaceRule, free_surface

if TYPE_CHECKING:  # pragma: no cover
    from tmill.analysis.accumulators import AnalysedFrame
    from tmill.frame import Collisions
    from tmill.io.runfile import RunFile

__all__ = [
    "Comminution", "ComminutionOptions", "ComminutionResult", "EnergyStats", "ImpactMaps",
    "ImpactSummary", "SensitivityRow", "breakage_models", "energy_stats", "nearest_frame",
]


def breakage_models(sigma0: float | None = None, modulus: float | None = None,
                    e50: float | None = None) -> tuple[WeibullStress, ImpactFracture]:
    """The stress and impact models of the command line: breakage.py's defaults, with σ₀
    (dyn/cm²), m and E₅₀(d₀) (erg/g) replaced where given. Without ``e50`` the impact scale
    follows σ₀ as the defaults tie them: E₅₀(d₀) = E50_REF (σ₀/σ₀_default)²."""
    base = WeibullStress()
    stress = replace(base, sigma0=base.sigma0 if sigma0 is None else float(sigma0),
                     modulus=base.modulus if modulus is None else float(modulus))
    tied = E50_REF * (stress.sigma0 / base.sigma0) ** 2
    return stress, ImpactFracture(e_inf=0.5 * (tied if e50 is None else float(e50)))


@dataclass(frozen=True)
class ComminutionOptions:
    """Settings of :class:`Comminution`: the breakage models ``stress`` and ``impact``; the
    ``spectrum`` binning; the free-surface ``surface`` rule; ``bins`` map cells per side; the
    sensitivity grid: σ₀ × ``sigma0_factors`` (the impact scale × factor²) and m ∈ ``moduli``;
    ``seed`` of the damage Monte Carlo (only with ``impact.damage``)."""

    stress: WeibullStress = field(default_factory=WeibullStress)
    impact: ImpactFracture = field(default_factory=ImpactFracture)
    spectrum: SpectrumOptions = field(default_factory=SpectrumOptions)
    surface: SurfaceRule = field(default_factory=SurfaceRule)
    bins: int = 40
    sigma0_factors: tuple[float, ...] = (0.5, 1.0, 2.0)
    moduli: tuple[float, ...] = (3.0, 5.0, 10.0)
    seed: int = 0

    def models(self, factor: float, modulus: float) -> tuple[WeibullStress, ImpactFracture]:
        """The sensitivity models: σ₀ × ``factor``, m = ``modulus``, E_∞ × factor²."""
        return (replace(self.stress, sigma0=self.stress.sigma0 * factor, modulus=modulus),
                replace(self.impact, e_inf=self.impact.e_inf * factor * factor))


@dataclass(frozen=True)
class ImpactMaps:
    """Expected impact breakage per second per cm² (1/(s cm²)), located at the contact point at
    first touch, (bins, bins) [iy, ix] on the grid of the pressure maps: ``all``,
    ``near_surface``; ``centres`` (bins,) cm; ``extent`` for imshow."""

    centres: np.ndarray
    extent: tuple[float, float, float, float]
    all: np.ndarray
    near_surface: np.ndarray


@dataclass(frozen=True)
class EnergyStats:
    """The specific impact energy ½ m_eff v_n² / m_c (erg/g, m_c the spectrum's mass) of one kind
    of collision: ``events``, ``mean`` and ``quantiles`` at ``levels`` (NaN without events)."""

    events: int
    mean: float
    levels: tuple[float, ...]
    quantiles: np.ndarray


def energy_stats(values: np.ndarray, levels: tuple[float, ...]) -> EnergyStats:
    """:class:`EnergyStats` of ``values`` (K,) erg/g (numpy's linear quantiles)."""
    v = np.asarray(values, dtype=np.float64)
    if not v.size:
        return EnergyStats(0, math.nan, tuple(levels), np.full(len(levels), math.nan))
    return EnergyStats(int(v.size), float(v.mean()), tuple(levels), np.quantile(v, levels))


@dataclass(frozen=True)
class ImpactSummary:
    """Impact breakage of the window: ``rates`` (:class:`ImpactRates`); ``near_surface`` and
    ``deep`` (1/s) by the contact point against the nearest frame's free surface; ``events``
    in the window and ``near_events`` of them near the surface; ``dropped``: recorded events of
    the analysed frames whose first touch lies before the window (left out);
    ``specific_impact``: {"all", "grain_grain", "grain_wall"} :class:`EnergyStats`."""

    rates: ImpactRates
    near_surface: float
    deep: float
    events: int
    near_events: int
    dropped: int
    specific_impact: dict[str, EnergyStats] = field(default_factory=dict)


@dataclass(frozen=True)
class SensitivityRow:
    """The rates (1/s) under σ₀ × ``sigma0_factor`` (``sigma0`` dyn/cm²), m = ``modulus`` and
    E₅₀(d₀) = ``e50`` erg/g; impact numbers NaN without collisions; ``total`` = stress + impact
    (the stress alone without collisions)."""

    sigma0_factor: float
    sigma0: float
    modulus: float
    e50: float
    stress: float
    stress_chain: float
    stress_nonchain: float
    impact: float
    impact_chain: float
    impact_near_surface: float
    total: float


@dataclass(frozen=True)
class ComminutionResult:
    """What :class:`Comminution` measured over ``duration_s`` (s) and ``frames`` analysed frames:
    ``stress`` rates and ``stress_maps``; with collisions (``has_collisions``) ``impact``,
    ``impact_maps`` and the collision ``spectrum`` (else None); ``surface_depth`` (cm) of the
    near-surface layer; ``sensitivity`` rows; ``options``."""

    duration_s: float
    frames: int
    has_collisions: bool
    options: ComminutionOptions
    stress: StressRates
    stress_maps: HazardMaps
    surface_depth: float
    impact: ImpactSummary | None = None
    impact_maps: ImpactMaps | None = None
    spectrum: CollisionSpectrum | None = None
    sensitivity: tuple[SensitivityRow, ...] = ()
    ledger: LedgerBalance | None = None  # the window's events against the energy ledger

    @property
    def total(self) -> float:
        """Stress plus impact breakage (1/s); the stress alone without collisions."""
        return self.stress.total + (self.impact.rates.total if self.impact else 0.0)


def nearest_frame(start: np.ndarray, frame_steps: np.ndarray) -> np.ndarray:
    """(E,) int64: the index of the frame (``frame_steps`` (F,) increasing) nearest to each
    first-touch step ``start`` (E,); ties go to the earlier frame, as in
    :func:`~tmill.analysis.breakage.nearest_frame_membership`."""
    steps = np.asarray(frame_steps, dtype=np.int64)
    s = np.asarray(start, dtype=np.int64)
    last = len(steps) - 1
    after = np.clip(np.searchsorted(steps, s), 0, last)
    before = np.clip(after - 1, 0, last)
    return np.where(np.abs(s - steps[before]) <= np.abs(steps[after] - s), before, after)


class Comminution:
    """Breakage rates and collision spectra of a run (module docstring).

    Standalone: ``Comminution(options).compute(run, **statistics_settings)`` runs a
    :class:`RunStatistics` with it (the chain rule and frame selection as its keywords) and
    returns self; read :attr:`result` and :meth:`summary`. Inside a statistics pass:
    ``RunStatistics(extra=[c])`` calls :meth:`begin`, :meth:`add` per frame and :meth:`finish`.

    In a run with breakage the grains are followed by id: the per-grain arrays have one column
    per grain id issued (``rf.n``, as the collisions' ``i``, ``j``), and a grain absent from a
    frame (broken, or not yet made) has no pressure there: its hazard counts as zero in that
    frame, and its per-grain stress rate is the mean over all analysed frames.
    """

    def __init__(self, options: ComminutionOptions | None = None) -> None:
        self.options = options or ComminutionOptions()
        self._result: ComminutionResult | None = None

    def compute(self, run: Any, **statistics: Any) -> Comminution:
        """Analyse ``run`` (a RunFile or a path) in a statistics pass of its own; returns self."""
        from tmill.analysis.statistics import RunStatistics

        RunStatistics(extra=[self], **statistics).compute(run)
        return self

    @property
    def result(self) -> ComminutionResult:
        if self._result is None:
            raise AttributeError("Comminution: call compute(run) first")
        return self._result

    # -- the accumulator protocol of RunStatistics -------------------------------------------
    def begin(self, rf: RunFile, frames: np.ndarray, half_width: float) -> None:
        """Get ready for the analysed ``frames`` (F,) of ``rf`` on maps of ``half_width`` cm."""
        self._rf, self._frames, self._half = rf, np.asarray(frames), float(half_width)
        nf, n = len(frames), rf.n
        self._pressure = np.zeros((nf, n))
        self._chain = np.zeros((nf, n), dtype=bool)
        # An absent grain is nowhere (NaN): the hazard maps then leave it out.
        self._position = np.full((nf, n, 2), np.nan) if rf.variable else np.zeros((nf, n, 2))
        self._radius, known = rf.radius, rf.radius
        if rf.variable:  # an id whose row was never written has no pressure either
            known = rf.radius[np.isfinite(rf.radius)]
            self._radius = np.where(np.isfinite(rf.radius), rf.radius, 1.0)
        self._rule = self.options.surface.resolved(known)
        self._near: list[np.ndarray] = []
        self._surface = None

    def add(self, fr: AnalysedFrame) -> None:
        """One analysed frame: its pressures, chain members and, with collisions, free surface."""
        t = fr.index
        cols = slice(None) if fr.ids is None else fr.ids  # by id when grains break
        self._pressure[t, cols] = np.nan_to_num(fr.pressure)
        self._chain[t, cols] = fr.in_chain
        self._position[t, cols] = fr.position
        if self._rf.has_collisions:
            radius = self._rf.radius if fr.radius is None else fr.radius
            surface = free_surface(fr.position, radius, self._half, self._rule,
                                   drum=self._rf.drum_diameter is not None)
            self._near.append(np.packbits(surface.near.reshape(-1)))
            self._surface = surface

    def finish(self) -> None:
        """The rates, maps, spectrum and sensitivity (reads the window's events once)."""
        rf, opt = self._rf, self.options
        # Frames are equally spaced; frame 0's events began after the measurement did, one
        # interval before it.
        every = (int(rf.step[1] - rf.step[0]) if rf.n_frames >= 2
                 else int(rf.scene.schedule.frame_every))
        a, b = int(self._frames[0]), int(self._frames[-1])
        first, last = int(rf.step[a]) - every, int(rf.step[b])
        duration = (last - first) * float(rf.scene.dt)
        stress = stress_rates(opt.stress, self._pressure, self._radius, self._chain)
        maps = hazard_maps(opt.stress, self._position, self._pressure, self._radius,
                           self._chain, self._half, opt.bins)
        parts: dict[str, Any] = {}
        events = None
        if rf.has_collisions:
            recorded = rf.collisions(a, b + 1)
            keep = (recorded.start >= first) & (recorded.start <= last)
            events = recorded.select(keep)
            parts = self._impacts(events, duration, int((~keep).sum()))
            # Frames a+1 … b's events, read once above: those that ended after frame a (a
            # frame at step S holds the events found ended by step S − 1).
            ends = rf.dissipation()[[a, b]]
            parts["ledger"] = ledger_balance(recorded.select(recorded.end >= rf.step[a]),
                                             ends[0], ends[1])
        self._result = ComminutionResult(
            duration_s=duration, frames=len(self._frames), has_collisions=rf.has_collisions,
            options=opt, stress=stress, stress_maps=maps, surface_depth=float(self._rule.depth),
            sensitivity=self._sensitivity(events, duration, parts.get("near_incidence")),
            **{k: v for k, v in parts.items() if k != "near_incidence"})
        self._pressure = self._position = None  # the result holds what is needed

    def summary(self) -> dict[str, Any]:
        """``{"breakage_rate": …, "collision_energy": …}`` for the run's summary."""
        from tmill.analysis.comminution_summary import comminution_summary

        return comminution_summary(self.result)

    # -- the parts -------------------------------------------------------------------------------
    def _steps(self) -> np.ndarray:
        return np.asarray(self._rf.step[self._frames], dtype=np.int64)

    def _near_events(self, events: Collisions) -> np.ndarray:
        """(E,) bool: the contact point at first touch near the nearest frame's free surface."""
        near = np.zeros(len(events), dtype=bool)
        if not len(events) or self._surface is None:
            return near
        f = nearest_frame(events.start, self._steps())
        cells = self._surface.cells(np.stack([events.x, events.y], axis=1))
        size = self._surface.bins ** 2
        for k in np.unique(f):
            sel = f == k
            mask = np.unpackbits(self._near[k], count=size).astype(bool)
            near[sel] = mask[cells[sel]]
        return near

    def _impacts(self, events: Collisions, duration: float, dropped: int) -> dict[str, Any]:
        rf, opt = self._rf, self.options
        member = nearest_frame_membership(events, self._steps(), self._chain)
        rng = np.random.default_rng(opt.seed) if opt.impact.damage else None
        rates = impact_rates(events, rf.mass, rf.radius, duration, opt.impact, in_chain=member,
                             rng=rng)
        inc = impact_incidences(events, rf.mass, rf.radius, opt.impact)
        near = self._near_events(events)
        near_inc = near[inc.event]
        per_event = np.bincount(inc.event, rates.expected, minlength=len(events))
        species = rf.species_id if rf.species_names else None
        spectrum = collision_spectrum(events, rf.mass, species, float(rf.scene.dt), duration,
                                      opt.spectrum)
        specific = impact_energy(events, rf.mass) / collision_mass(events, rf.mass,
                                                                   opt.spectrum.mass)
        wall, levels = np.asarray(events.with_wall), opt.spectrum.quantiles
        summary = ImpactSummary(
            rates=rates, near_surface=float(rates.expected[near_inc].sum()) / duration,
            deep=float(rates.expected[~near_inc].sum()) / duration, events=len(events),
            near_events=int(near.sum()), dropped=dropped,
            specific_impact={"all": energy_stats(specific, levels),
                             "grain_grain": energy_stats(specific[~wall], levels),
                             "grain_wall": energy_stats(specific[wall], levels)})
        return {"impact": summary, "spectrum": spectrum, "near_incidence": (inc, near_inc),
                "impact_maps": self._impact_maps(events, per_event, near, duration)}

    def _impact_maps(self, events: Collisions, per_event: np.ndarray, near: np.ndarray,
                     duration: float) -> ImpactMaps:
        h, b = self._half, self.options.bins
        edges = np.linspace(-h, h, b + 1)
        area = (2.0 * h / b) ** 2

        def density(w: np.ndarray) -> np.ndarray:
            counts, _, _ = np.histogram2d(events.y, events.x, bins=(edges, edges), weights=w)
            return counts / (duration * area)

        return ImpactMaps(centres=0.5 * (edges[1:] + edges[:-1]), extent=(-h, h, -h, h),
                          all=density(per_event), near_surface=density(per_event * near))

    def _sensitivity(self, events: Collisions | None, duration: float,
                     near_incidence: Any) -> tuple[SensitivityRow, ...]:
        rf, opt = self._rf, self.options
        member = (nearest_frame_membership(events, self._steps(), self._chain)
                  if events is not None else None)
        rows = []
        for factor in opt.sigma0_factors:
            impact = [math.nan] * 3
            _, imp_model = opt.models(factor, opt.stress.modulus)
            if events is not None and not imp_model.damage:
                _, near_inc = near_incidence
                r = impact_rates(events, rf.mass, rf.radius, duration, imp_model, in_chain=member)
                impact = [r.total, r.chain, float(r.expected[near_inc].sum()) / duration]
            for m in opt.moduli:
                st_model, _ = opt.models(factor, m)
                s = stress_rates(st_model, self._pressure, self._radius, self._chain)
                total = s.total + (0.0 if math.isnan(impact[0]) else impact[0])
                rows.append(SensitivityRow(
                    sigma0_factor=float(factor), sigma0=st_model.sigma0, modulus=float(m),
                    e50=2.0 * imp_model.e_inf, stress=s.total, stress_chain=s.chain,
                    stress_nonchain=s.nonchain, impact=impact[0], impact_chain=impact[1],
                    impact_near_surface=impact[2], total=total))
        return tuple(rows)
