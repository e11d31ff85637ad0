"""The claims of Buchholtz & Pöschel (1997), judged from :meth:`RunStatistics.summary` dicts.

:func:`evaluate_claims` takes the summaries of the three regimes (any order) and returns one
:class:`Claim` per statement of the paper: its wording, the verdict (holds / does not hold /
undetermined), the numbers behind it and the criterion, stated so that a reader can check it.
Plain Python: a report can be re-derived from the summary JSON files alone. Summary units: cm,
dyn, degrees.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["FAILS", "HOLDS", "UNKNOWN", "Claim", "evaluate_claims", "num", "regime"]

# Criteria of the verdicts (docs/analysis.md explains each choice).
EXP_MIN_POINTS = 4  # lengths with ≥ 3 chains in the fit
EXP_MIN_R2 = 0.9  # weighted R² of the straight line in ln(frequency) vs L
GROWTH_MIN_POINTS = 3  # lengths with ≥ 5 chains in the trend
GROWTH_MIN_RHO = 0.7  # Spearman ρ of mean max pressure vs L
GROWTH_SIGMAS = 2.0  # slope at least this many standard errors above zero
BOTTOM_MAX_ANGLE = 45.0  # degrees from the lowest point of the drum
WALL_MAX_FRACTION = 0.125  # distance from the wall ≤ D/8 (1 cm in the 8 cm drum)
RATIO_P99_RANGE = (30.0, 300.0)  # "up to ~100 times": the 99th percentile within ×/÷ 3 of 100

#: A verdict is flagged *borderline* when a deciding number lies this close to its threshold
#: (relative; absolute margins instead for R² ±0.02, Spearman ρ ±0.05, slope ±0.5 σ), so that a
#: reader does not take a coin flip for a result.
BORDERLINE = 0.1

HOLDS, FAILS, UNKNOWN = "holds", "does not hold", "undetermined"


@dataclass(frozen=True)
class Claim:
    """One claim of the paper: its wording, the verdict, the numbers behind it, the criterion,
    ``borderline`` (empty, or which deciding numbers sit near their thresholds), a ``short``
    name and the ``deciding`` numbers in a few words, regimes slowest first (the variants
    table)."""

    claim: str
    verdict: str
    evidence: str
    criterion: str
    borderline: str = ""
    short: str = ""
    deciding: str = ""


def _each(values: Sequence[str]) -> str:
    """``"a / b / c"``: one value per regime, slowest first."""
    return " / ".join(values)


def _near(value: Any, threshold: float, tol: float | None = None) -> bool:
    """True if ``value`` lies within ``tol`` (absolute; default BORDERLINE × |threshold|) of
    ``threshold``."""
    if value is None or not math.isfinite(value):
        return False
    return abs(value - threshold) <= (BORDERLINE * abs(threshold) if tol is None else tol)


def num(v: Any, spec: str = ".3g") -> str:
    """``v`` formatted by ``spec``; "n/a" for None and non-finite floats."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:{spec}}"


def regime(s: dict[str, Any]) -> str:
    """``"Ω = 2 rad/s"`` of a summary."""
    return f"Ω = {num(s.get('drum_omega'), 'g')} rad/s"


def _exponential(s: dict[str, Any], flags: list[str]) -> tuple[bool | None, str]:
    d = s["chain_length_decay"]
    if not d.get("points"):
        return None, f"{regime(s)}: no length with ≥ {d.get('min_count', 3)} chains"
    ok = bool(d["decays"] and d["points"] >= EXP_MIN_POINTS and (d["r2"] or 0) >= EXP_MIN_R2)
    if d["decays"] and _near(d["r2"], EXP_MIN_R2, 0.02):
        flags.append(f"{regime(s)}: R² = {num(d['r2'], '.3f')} vs {EXP_MIN_R2}")
    return ok, (f"{regime(s)}: L₀ = {num(d['L0'])} ± {num(d['L0_err'], '.2g')}, R² = "
                f"{num(d['r2'], '.3f')} over L = {d['L_min']}..{d['L_max']} "
                f"({d['points']} lengths)")


def _growth(s: dict[str, Any], flags: list[str]) -> tuple[bool | None, str]:
    t = s["max_pressure_vs_length"]
    text = (f"{regime(s)}: slope {num(t['slope'])} ± {num(t['slope_err'], '.2g')} dyn/grain, "
            f"Spearman ρ = {num(t['spearman'], '.2f')}, max P at L = {t['L_max']} / at L = 2: "
            f"{num(t['growth_ratio'], '.2f')} ({t['points']} lengths with ≥ "
            f"{t['min_chains']} chains)")
    if (t.get("points") or 0) < GROWTH_MIN_POINTS or t["slope"] is None:
        return None, text
    err = t["slope_err"] or 0.0
    grows = bool((t["spearman"] or 0) >= GROWTH_MIN_RHO and t["slope"] > GROWTH_SIGMAS * err)
    if _near(t["spearman"], GROWTH_MIN_RHO, 0.05):
        flags.append(f"{regime(s)}: ρ = {num(t['spearman'], '.2f')} vs {GROWTH_MIN_RHO}")
    if err > 0 and _near(t["slope"] / err, GROWTH_SIGMAS, 0.5):
        sig = t["slope"] / err
        flags.append(f"{regime(s)}: slope = {num(sig, '.2f')} σ vs {GROWTH_SIGMAS:g} σ")
    return grows, text


def _bottom_wall(s: dict[str, Any], flags: list[str]) -> tuple[bool | None, str]:
    sm = s["stress_maximum"]
    d = s.get("drum_diameter")
    if sm.get("angle_deg") is None or not d:
        return None, f"{regime(s)}: no grain above {num(sm.get('threshold'), 'g')} dyn"
    near = sm["distance_from_wall"] <= WALL_MAX_FRACTION * d
    ok = bool(abs(sm["angle_deg"]) <= BOTTOM_MAX_ANGLE and near)
    if _near(abs(sm["angle_deg"]), BOTTOM_MAX_ANGLE):
        ang = num(sm["angle_deg"], ".0f")
        flags.append(f"{regime(s)}: angle {ang}° vs ±{BOTTOM_MAX_ANGLE:g}°")
    if _near(sm["distance_from_wall"], WALL_MAX_FRACTION * d):
        flags.append(f"{regime(s)}: wall distance {num(sm['distance_from_wall'], '.2f')} cm vs "
              f"{WALL_MAX_FRACTION * d:.2g} cm")
    return ok, (f"{regime(s)}: peak {num(sm['angle_deg'], '.0f')}° from the bottom, "
                f"{num(sm['distance_from_wall'], '.2f')} cm from the wall (all P > "
                f"{num(sm['threshold'], 'g')} dyn grains: mean angle "
                f"{num(sm['events_mean_angle_deg'], '.0f')}°, median wall distance "
                f"{num(sm['events_median_wall_distance'], '.2f')} cm)")


def _peak(sm: dict[str, Any]) -> str:
    """The stress maximum's angle and wall distance, and how many grain-frames it rests on."""
    if sm.get("angle_deg") is None:
        return f"no grain above {num(sm.get('threshold'), 'g')} dyn"
    return (f"{num(sm['angle_deg'], '.0f')}°, {num(sm.get('distance_from_wall'), '.2f')} cm "
            f"(n = {sm.get('events', '?')})")


def _sigmas(t: dict[str, Any]) -> str:
    """The max-pressure trend's slope in standard errors, or "n/a"."""
    slope, err = t.get("slope"), t.get("slope_err")
    return num(slope / err, ".1f") if slope is not None and err else "n/a"


def _combine(parts: Sequence[bool | None]) -> str:
    if any(p is None for p in parts):
        return UNKNOWN
    return HOLDS if all(parts) else FAILS


def _claim_exponential(runs: Sequence[dict[str, Any]]) -> Claim:
    flags: list[str] = []
    results = [_exponential(s, flags) for s in runs]
    return Claim(
        "The frequency of force chains decreases almost exponentially with their length L "
        "(fig. 2 left).",
        _combine([r[0] for r in results]), "; ".join(r[1] for r in results),
        f"in every regime: a decaying weighted fit of ln(frequency) vs L with R² ≥ {EXP_MIN_R2} "
        f"over ≥ {EXP_MIN_POINTS} lengths that have ≥ 3 chains", "; ".join(flags),
        "chain lengths decay exponentially",
        "R² " + _each([num(s["chain_length_decay"].get("r2"), ".2f") if
                       s["chain_length_decay"].get("decays") else "no decay" for s in runs])
        + "; lengths " + _each([f"{s['chain_length_decay'].get('points') or 0}" for s in runs]),
    )


def _claim_growth(runs: Sequence[dict[str, Any]]) -> Claim:
    flags: list[str] = []
    results = [_growth(s, flags) for s in runs]
    parts = [r[0] for r in results[:-1]] + [
        None if results[-1][0] is None else not results[-1][0]]
    return Claim(
        "The mean maximal pressure in a chain grows with its length at Ω = 2 and 10 rad/s, "
        "but shows no such dependence at 19 rad/s (fig. 2 right).",
        _combine(parts), "; ".join(r[1] for r in results),
        f"'grows': Spearman ρ ≥ {GROWTH_MIN_RHO} and slope > {GROWTH_SIGMAS:g} σ over ≥ "
        f"{GROWTH_MIN_POINTS} lengths with ≥ 5 chains; required for the slower regimes, "
        "required *not* to hold for the fastest", "; ".join(flags),
        "max P grows with L at 2 and 10, not at 19 rad/s",
        "grows " + _each(["?" if r[0] is None else ("yes" if r[0] else "no") for r in results])
        + "; ρ " + _each([num(s["max_pressure_vs_length"].get("spearman"), ".2f") for s in runs])
        + "; slope/σ " + _each([_sigmas(s["max_pressure_vs_length"]) for s in runs]),
    )


def _claim_bottom_wall(runs: Sequence[dict[str, Any]], slow: Sequence[dict[str, Any]],
                       fast: dict[str, Any]) -> Claim:
    flags: list[str] = []
    results = [_bottom_wall(s, flags) for s in slow]
    # The fastest regime is listed, not judged: its margins do not matter.
    results += [_bottom_wall(s, []) for s in runs[len(slow):]]
    return Claim(
        "The maxima of the time-averaged distribution of grains with P_i > 3000 dyn lie at the "
        "bottom of the cylinder near the wall (figs. 4–5).",
        _combine([r[0] for r in results[: len(slow)]]), "; ".join(r[1] for r in results),
        f"for the slower regimes: the peak of the smoothed map of P_i > 3000 dyn grains per frame "
        f"within {BOTTOM_MAX_ANGLE:g}° of the bottom and within D/8 = "
        f"{num(WALL_MAX_FRACTION * (fast.get('drum_diameter') or 0), '.2g')} cm of the wall "
        "(the fastest regime is listed, not judged)", "; ".join(flags),
        "stress maximum at the bottom, near the wall",
        _each([_peak(s["stress_maximum"]) for s in slow]),
    )


def _claim_fewer_high(runs: Sequence[dict[str, Any]]) -> Claim:
    frac = [s["pressure_fraction_above"].get("3000") for s in runs]
    known = all(f is not None for f in frac)
    ok = known and all(frac[-1] < f for f in frac[:-1])
    flags = []
    if known and _near(frac[-1], min(frac[:-1])):
        flags.append(f"fastest {num(100 * frac[-1], '.2f')} % vs "
                     f"{num(100 * min(frac[:-1]), '.2f')} %")
    return Claim(
        "Fewer grains feel high pressure at Ω = 19 rad/s than at 2 and 10 rad/s "
        "(fig. 6 vs figs. 4–5).",
        UNKNOWN if not known else (HOLDS if ok else FAILS),
        "; ".join(f"{regime(s)}: {num(100 * f if f is not None else None, '.2f')} % of "
                  "grain-frames above 3000 dyn" for s, f in zip(runs, frac, strict=True)),
        "the fraction of grain-frames with P_i > 3000 dyn is smallest in the fastest regime",
        "; ".join(flags), "fewer grains above 3000 dyn at 19 rad/s",
        _each([num(None if f is None else 100 * f, ".1f") for f in frac]) + " %",
    )


def _claim_ratio(runs: Sequence[dict[str, Any]]) -> Claim:
    ratios = [s["pressure_ratio"] for s in runs]
    lo, hi = RATIO_P99_RANGE
    parts = [None if r.get("p99") is None else lo <= r["p99"] <= hi for r in ratios]
    flags = []
    for sm, r in zip(runs, ratios, strict=True):
        if _near(r.get("p99"), lo) or _near(r.get("p99"), hi):
            flags.append(f"{regime(sm)}: 99th percentile {num(r['p99'])} vs [{lo:g}, {hi:g}]")
    return Claim(
        "Grains in force chains feel pressures up to ~100 times the local average P_i^(av) of "
        "non-chain grains within 4 R̄.",
        _combine(parts),
        "; ".join(f"{regime(s)}: median {num(r.get('median'))}, 99th percentile "
                  f"{num(r.get('p99'))}, max {num(r.get('max'))}"
                  for s, r in zip(runs, ratios, strict=True)),
        f"in every regime the 99th percentile of P_i/P_i^(av) over chain grain-frames lies in "
        f"[{lo:g}, {hi:g}] (within a factor 3 of 100)", "; ".join(flags),
        "chain grains up to ~100 × P_i^(av)", "p99 " + _each([num(r.get("p99"), ".0f")
                                                             for r in ratios]),
    )


def evaluate_claims(summaries: Sequence[dict[str, Any]]) -> list[Claim]:
    """Judge the paper's claims from the summaries of the three regimes (any order; sorted by Ω).

    With fewer than three runs only the per-regime claims that make sense are judged against the
    slowest runs; the comparison with Ω = 19 rad/s needs the fastest run to be distinct.
    """
    runs = sorted(summaries, key=lambda s: s.get("drum_omega") or 0.0)
    if not runs:
        return []
    slow, fast = runs[:-1] or runs, runs[-1]
    claims = [_claim_exponential(runs)]
    if len(runs) >= 2:
        claims.append(_claim_growth(runs))
    claims.append(_claim_bottom_wall(runs, slow, fast))
    if len(runs) >= 2:
        claims.append(_claim_fewer_high(runs))
    claims.append(_claim_ratio(runs))
    return claims
