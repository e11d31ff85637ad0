"""The small cases of the study at one (scheme, dt): impacts, their RK4 reference, the incline and
the conservative gas, each reduced to its errors (see :mod:`tmill.validation`). cgs units."""

from __future__ import annotations

import math

import numpy as np

from tmill.bench.accuracy.plan import GAMMA_N, GAMMA_T, HEADON_GEOMETRIES, STIFFNESS, Plan, Scheme
from tmill.bench.accuracy.results import GasDrift, ImpactErrors, InclineErrors, Reference
from tmill.validation.cases import ImpactResult


def _headon_errors(rs: list[ImpactResult], clamp: bool) -> tuple[np.ndarray, ...]:
    """Relative errors (K,) of e_n, t_c and ξ_max of K head-on impacts against the exact law."""
    from tmill.validation.exact import HeadOn

    en, tc, xi = [], [], []
    for r in rs:
        ex = HeadOn(STIFFNESS, GAMMA_N, r.meff, r.impact.g_n)
        en.append(r.restitution_n / ex.restitution(clamp) - 1.0)
        tc.append(r.contact_time / ex.contact_time(clamp) - 1.0)
        xi.append(r.max_overlap / ex.max_overlap - 1.0)
    return np.array(en), np.array(tc), np.array(xi)


def _speed_spread(rs: list[ImpactResult], en: np.ndarray) -> float:
    """Largest spread of the e_n error among impacts that differ only in speed: the law is
    linear, so they must agree."""
    groups: dict[tuple, list[float]] = {}
    for r, e in zip(rs, en.tolist(), strict=True):
        it = r.impact
        groups.setdefault((it.kind, it.r_a, it.r_b, it.phase), []).append(e)
    return max((max(v) - min(v) for v in groups.values() if len(v) > 1), default=0.0)


def _by_geometry(rs: list[ImpactResult], en: np.ndarray) -> dict[str, float]:
    """Worst |e_n error| per head-on geometry, named like "pair 0.05/0.11" or "wall 0.05"."""
    out = {}
    for kind, ra, rb in HEADON_GEOMETRIES:
        sel = [q for q, r in enumerate(rs) if (r.impact.kind, r.impact.r_a, r.impact.r_b)
               == (kind, ra, rb)]
        if sel:
            name = f"{kind} {ra:g}" + (f"/{rb:g}" if kind == "pair" else "")
            out[name] = float(np.abs(en[sel]).max())
    return out


def impact_errors(plan: Plan, scheme: Scheme, dt: float, clamp: bool,
                  ref: Reference) -> ImpactErrors:
    """Run every impact of the plan at (scheme, dt, clamp) in one scene; errors against the
    exact values (head-on) and the reference ``ref`` (oblique)."""
    from tmill.validation.cases import impacts

    rs = impacts(list(plan.headon + plan.oblique + plan.limits), dt, scheme.scheme, scheme.c0,
                 clamp=clamp)
    nh, no = len(plan.headon), len(plan.oblique)
    en_a, tc_a, xi_a = _headon_errors(rs[:nh], clamp)
    eng_et = np.array([r.restitution_t for r in rs[nh:]])
    obl = (eng_et - np.array(ref.restitution_t))[:no]
    return ImpactErrors(
        en_max=float(np.abs(en_a).max()), en_mean=float(en_a.mean()),
        en_rms=float(np.sqrt((en_a**2).mean())),
        tc_max=float(np.abs(tc_a).max()), tc_mean=float(tc_a.mean()),
        xi_max=float(np.abs(xi_a).max()), xi_mean=float(xi_a.mean()),
        speed_spread=float(_speed_spread(rs[:nh], en_a)),
        et_max=float(np.abs(obl).max()) if obl.size else float("nan"),
        et_rms=float(np.sqrt((obl**2).mean())) if obl.size else float("nan"),
        et=tuple(eng_et.tolist()), en_by_geometry=_by_geometry(rs[:nh], en_a),
    )


def reference_for(plan: Plan, clamp: bool) -> Reference:
    """RK4 reference for the oblique and limit impacts, and its own convergence check (the
    same at half the steps per contact)."""
    from tmill.validation.reference import reference_impacts

    items = plan.oblique + plan.limits
    if not items:
        return Reference((), (), 0.0)
    args = (np.array([it.kind == "wall" for it in items]), [it.r_a for it in items],
            [it.r_b for it in items], [it.g_n for it in items], [it.g_t for it in items])
    fine = reference_impacts(*args, clamp=clamp, steps_per_contact=plan.ref_steps)
    coarse = reference_impacts(*args, clamp=clamp, steps_per_contact=plan.ref_steps // 2)
    return Reference(tuple(fine.restitution_t.tolist()), tuple(fine.restitution_n.tolist()),
                     float(np.abs(fine.restitution_t - coarse.restitution_t).max()),
                     plan.ref_steps)


def incline_errors(plan: Plan, scheme: Scheme, dt: float) -> InclineErrors:
    """Relative errors of both incline regimes (docs/model.md), μ = 0.1, θ = 10° and 30°."""
    from tmill.validation import exact
    from tmill.validation.cases import inclines

    mu, radius, g = 0.1, 0.1, 981.0
    r = inclines(10.0, 30.0, mu, radius, g, plan.incline_duration, dt, scheme.scheme, scheme.c0)
    t1, t2 = math.radians(10.0), math.radians(30.0)
    a_slide, alpha = exact.incline_sliding(g, t2, mu, radius)
    errs = {
        "roll_acceleration": r.roll.acceleration / exact.incline_rolling_acceleration(g, t1) - 1,
        "creep_speed": r.roll.slip_speed / exact.incline_creep_speed(g, t1, GAMMA_T) - 1,
        "slide_acceleration": r.slide.acceleration / a_slide - 1,
        "slide_spin_acceleration": r.slide.spin_acceleration / alpha - 1,
    }
    errs["max"] = max(abs(v) for v in errs.values())
    return InclineErrors(**{k: float(v) for k, v in errs.items()})


def gas_drift(plan: Plan, scheme: Scheme, dt: float) -> GasDrift:
    """Energy drift of the conservative gas per 10⁵ steps (signed) and max |ΔE|/E₀."""
    from tmill.validation.cases import conservative_gas

    r = conservative_gas(dt, scheme.scheme, scheme.c0, n=plan.gas_n, steps=plan.gas_steps,
                         samples=20)
    return GasDrift(r.drift, r.max_error, plan.gas_steps)
