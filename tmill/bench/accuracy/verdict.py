"""What the results say: the drum against its noise, the worst contact errors, the recommendation.

Derived from :class:`~tmill.bench.accuracy.results.Results` alone, so the report can be rebuilt
from results.json. Errors are relative except ε_t (absolute); costs are wall s per simulated s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tmill.bench.accuracy.plan import DEFAULT, DEFAULT_DT, DRUM_STATS, SCHEMES, dt_key
from tmill.bench.accuracy.results import DrumRun, Results

#: Accuracy targets of the recommendation: worst relative error of e_n, t_c, ξ_max, the
#: incline, and absolute error of ε_t, at every impact radius, speed and touch phase.
TARGETS = (1e-2, 3e-3, 1e-3)

#: Drum-level target: every paper statistic within Z_TOL σ_Δ of the reference, the energy ledger
#: closed to LEDGER_TOL per revolution, and contact-level errors ≤ DRUM_CONTACT_TOL. Z_TOL = 3:
#: σ comes from six runs and five statistics are compared, so |z| ≈ 2–3 happens by chance
#: (Student t, 5 degrees of freedom: P(|t| > 3) ≈ 3 % per statistic, ~14 % for the largest of
#: five).
Z_TOL, LEDGER_TOL, DRUM_CONTACT_TOL = 3.0, 1e-3, 1e-2


@dataclass(frozen=True)
class StatSpread:
    """One drum statistic: the reference runs' values and mean, the seed runs' values and
    their standard deviation σ (one run's spread; NaN with fewer than two seeds)."""

    label: str
    unit: str
    ref_mean: float
    ref_values: tuple[float, ...]
    seed_values: tuple[float, ...]
    sigma: float


@dataclass(frozen=True)
class RunComparison:
    """One seed-0 drum run against the reference: per statistic its value, the difference Δ
    and z = Δ/σ_Δ; the largest finite |z| and the run's worst relative ledger residual."""

    scheme: str
    dt: float
    value: dict[str, float | None]
    delta: dict[str, float]
    z: dict[str, float]
    z_max: float
    ledger: float | None


@dataclass(frozen=True)
class DrumComparison:
    stats: dict[str, StatSpread]
    runs: tuple[RunComparison, ...]
    n_ref: int
    n_seeds: int


def _spread(label: str, unit: str, ref: list[float | None],
            seeds: list[float | None]) -> StatSpread:
    rv = np.array([v for v in ref if v is not None], dtype=float)
    sv = np.array([v for v in seeds if v is not None], dtype=float)
    sigma = float(sv.std(ddof=1)) if sv.size >= 2 else float("nan")
    return StatSpread(label, unit, float(rv.mean()) if rv.size else float("nan"),
                      tuple(rv.tolist()), tuple(sv.tolist()), sigma)


def _compare(r: DrumRun, stats: dict[str, StatSpread]) -> RunComparison:
    value: dict[str, float | None] = {}
    delta: dict[str, float] = {}
    z: dict[str, float] = {}
    for key, _label, _unit in DRUM_STATS:
        st = stats[key]
        # A single run against the mean of n_ref reference runs, both with spread σ.
        sig_d = st.sigma * math.sqrt(1.0 + 1.0 / max(len(st.ref_values), 1))
        v = r.stat(key)
        d = (v - st.ref_mean) if v is not None else float("nan")
        value[key] = v
        delta[key] = d
        z[key] = d / sig_d if sig_d and math.isfinite(sig_d) else float("nan")
    zs = [abs(x) for x in z.values() if math.isfinite(x)]
    return RunComparison(r.scheme, r.dt, value, delta, z, max(zs) if zs else float("nan"),
                         r.ledger.relative_residual)


def drum_comparison(res: Results) -> DrumComparison:
    """Per statistic: the reference mean (over the reference seeds at ``plan.ref_dt``) and the
    single-run spread σ (over the seeds at the default scheme and dt); for every other seed-0
    run its value, Δ to the reference and Δ in units of σ_Δ = σ √(1 + 1/n_ref)."""
    runs = res.drum.runs
    ref_dt = res.plan.ref_dt
    ref = [r for r in runs if r.scheme == DEFAULT.key and dt_key(r.dt) == dt_key(ref_dt)]
    seeds = [r for r in runs if r.scheme == DEFAULT.key and dt_key(r.dt) == dt_key(DEFAULT_DT)]
    stats = {key: _spread(label, unit, [r.stat(key) for r in ref], [r.stat(key) for r in seeds])
             for key, label, unit in DRUM_STATS}
    rows = tuple(_compare(r, stats) for r in runs
                 if not (r.seed != 0 or dt_key(r.dt) == dt_key(ref_dt)))
    return DrumComparison(stats, rows, len(ref), len(seeds))


@dataclass(frozen=True)
class ContactErrors:
    """Worst contact-level errors at one (scheme, dt) over both clamps: e_n, t_c, ξ_max and the
    incline relative, ε_t absolute against the reference, |gas drift| per 10⁵ steps; NaN where
    not measured."""

    en: float
    tc: float
    xi: float
    et: float
    incline: float
    drift: float

    def contact_values(self) -> list[float]:
        """The finite errors that the targets bound (all but the drift), in field order."""
        return [v for v in (self.en, self.tc, self.xi, self.et, self.incline)
                if math.isfinite(v)]


def contact_error(res: Results, key: str, dt: float) -> ContactErrors:
    """The worst contact-level errors of scheme ``key`` at ``dt`` (s)."""
    en = tc = xi = et = 0.0
    seen = False
    for ck in res.impacts:
        r = res.impact_at(ck, key, dt)
        if r is None:
            continue
        seen = True
        en, tc, xi = max(en, r.en_max), max(tc, r.tc_max), max(xi, r.xi_max)
        if r.et_max is not None:
            et = max(et, r.et_max)
    if not seen:
        en = tc = xi = et = float("nan")
    inc = res.incline_at(key, dt)
    dr = res.drift_at(key, dt)
    return ContactErrors(en, tc, xi, et, inc.max if inc else float("nan"),
                         abs(dr.drift_per_1e5) if dr else float("nan"))


@dataclass(frozen=True)
class SchemeChoice:
    """The largest dt (s) of a scheme that meets a target, its cost; None if none does."""

    dt: float | None
    cost: float | None  # wall s per simulated s
    us_per_step: float | None


@dataclass(frozen=True)
class TargetChoice:
    per_scheme: dict[str, SchemeChoice]
    cheapest: str | None  # scheme key


def _largest_dt(res: Results, key: str, tol: float, dts: list[float],
                broken: set[tuple[str, str]]) -> float | None:
    best = None
    for dt in dts:  # ascending: errors are not monotone in dt, so stop at the first failure
        vals = contact_error(res, key, dt).contact_values()
        if not vals or max(vals) > tol or (key, dt_key(dt)) in broken:
            break
        best = dt
    return best


def recommend(res: Results) -> dict[str, TargetChoice]:
    """For each of :data:`TARGETS` (keyed ``f"{tol:g}"``): per scheme the largest dt of the grid
    that meets it together with every smaller dt and at which the drum's energy ledger, where
    measured, closes; its cost, and the cheapest scheme."""
    dts = sorted(res.plan.dts)
    # Gear's converged ledger residual is ≤ 10⁻⁵, so a failure marks friction chatter and rules
    # that dt out; Verlet's residual is its smooth first-order error, judged by the drum target.
    broken = {(r.scheme, dt_key(r.dt)) for r in res.drum.runs
              if r.scheme != "verlet" and r.ledger.relative_residual is not None
              and abs(r.ledger.relative_residual) > LEDGER_TOL}
    out: dict[str, TargetChoice] = {}
    for tol in TARGETS:
        per: dict[str, SchemeChoice] = {}
        for s in SCHEMES:
            best = _largest_dt(res, s.key, tol, dts, broken)
            c = res.cost_at(s.key, best) if best is not None else None
            per[s.key] = SchemeChoice(best, c.s_per_sim_s if c else None,
                                      c.us_per_step if c else None)
        ok = [(v.cost, k) for k, v in per.items() if v.cost is not None]
        out[f"{tol:g}"] = TargetChoice(per, min(ok)[1] if ok else None)
    return out


@dataclass(frozen=True)
class DrumCandidate:
    """One drum run judged by the drum-level target: its largest |z|, ledger residual, worst
    contact-level error and cost (wall s per simulated s)."""

    scheme: str
    dt: float
    ok: bool
    z_max: float
    ledger: float | None
    contact: float
    cost: float | None


@dataclass(frozen=True)
class DrumChoice:
    rows: tuple[DrumCandidate, ...]
    best: DrumCandidate | None  # the cheapest that meets the target


def recommend_drum(res: Results, comp: DrumComparison) -> DrumChoice:
    """Among the drum runs: which (scheme, dt) meet the drum-level target, and the cheapest."""
    rows = []
    for r in comp.runs:
        worst = max(contact_error(res, r.scheme, r.dt).contact_values())
        c = res.cost_at(r.scheme, r.dt)
        ok = (math.isfinite(r.z_max) and r.z_max < Z_TOL and r.ledger is not None
              and abs(r.ledger) < LEDGER_TOL and worst <= DRUM_CONTACT_TOL)
        rows.append(DrumCandidate(r.scheme, r.dt, ok, r.z_max, r.ledger, worst,
                                  c.s_per_sim_s if c else None))
    good = [x for x in rows if x.ok and x.cost is not None]
    best = min(good, key=lambda x: x.cost) if good else None
    return DrumChoice(tuple(rows), best)
