"""The history laws' part of the study (hooke_history, hertz_history; docs/model.md): head-on
e_n and t_c and oblique ε_t at one (law, scheme, dt), all impacts in one scene, against the
closed forms and the RK4 reference of :mod:`tmill.validation.history_reference`. The normal
force is clamped (F_N ≥ 0), where Walton's sliding limit is exact. cgs units.
"""

from __future__ import annotations

import math

import numpy as np

from tmill.bench.accuracy.plan import HISTORY_CONTACT, Plan, Scheme
from tmill.bench.accuracy.results import HistoryErrors, HistoryReference
from tmill.validation.cases import Impact

#: The part's normal force: clamped (LAMMPS's limit_damping).
CLAMP = True


def _unique(items: tuple[Impact, ...]) -> tuple[list[Impact], list[int]]:
    """The distinct impacts up to the touch phase (the reference does not depend on it), and
    each item's index among them."""
    keys: dict[tuple, int] = {}
    first: list[Impact] = []
    index = []
    for it in items:
        k = (it.kind, it.r_a, it.r_b, it.g_n, it.g_t)
        if k not in keys:
            keys[k] = len(first)
            first.append(it)
        index.append(keys[k])
    return first, index


def _rk4(items: list[Impact], law_name: str, steps: int) -> tuple[object, float]:
    """The converged RK4 reference of ``items`` under law ``law_name`` and its uncertainty."""
    from tmill.validation.history_cases import law_of
    from tmill.validation.history_reference import converged

    law = law_of(HISTORY_CONTACT[law_name], CLAMP)
    return converged(np.array([it.kind == "wall" for it in items]), [it.r_a for it in items],
                     [it.r_b or 1.0 for it in items], [it.g_n for it in items],
                     [it.g_t for it in items], law, steps_per_contact=steps)


def history_reference(plan: Plan, law_name: str) -> HistoryReference:
    """The references of law ``law_name`` for the plan's history impacts: head-on e_n and t_c
    (Hooke: closed form; Hertz: RK4) and oblique ε_t (RK4), each in plan order."""
    from tmill.scene import masses
    from tmill.validation.exact import HeadOn
    from tmill.validation.history_cases import law_of

    law = law_of(HISTORY_CONTACT[law_name], CLAMP)
    heads, h_index = _unique(plan.history_headon)
    uncertainty = 0.0
    if law.hertz:
        ref, uncertainty = _rk4(heads, law_name, plan.history_ref_steps)
        en, tc = ref.restitution_n.tolist(), ref.contact_time.tolist()
    else:
        en, tc = [], []
        for it in heads:
            m = masses(np.array([it.r_a, it.r_b or it.r_a]), 2.5, "disc")[0]
            meff = m[0] if it.kind == "wall" else m[0] * m[1] / (m[0] + m[1])
            exact = HeadOn(law.stiffness, law.gamma_n, meff, it.g_n)
            en.append(exact.restitution(CLAMP))
            tc.append(exact.contact_time(CLAMP))
    obl, o_index = _unique(plan.history_oblique)
    et: list[float] = []
    if obl:
        ref, unc = _rk4(obl, law_name, plan.history_ref_steps)
        et, uncertainty = ref.restitution_t.tolist(), max(uncertainty, unc)
    return HistoryReference(tuple(en[q] for q in h_index), tuple(tc[q] for q in h_index),
                            tuple(et[q] for q in o_index), float(uncertainty),
                            plan.history_ref_steps)


def _bias(items: tuple[Impact, ...], err: np.ndarray) -> float:
    """The worst |mean error over the touch phases| of one impact."""
    groups: dict[tuple, list[float]] = {}
    for it, e in zip(items, err.tolist(), strict=True):
        groups.setdefault((it.kind, it.r_a, it.r_b, it.g_n, it.g_t), []).append(e)
    return max((abs(float(np.mean(v))) for v in groups.values()), default=math.nan)


def history_errors(plan: Plan, law_name: str, scheme: Scheme, dt: float,
                   ref: HistoryReference) -> HistoryErrors:
    """Run the plan's history impacts under ``law_name`` at (scheme, dt) in one scene and
    compare them with ``ref``; NaN and the message where the scene check refuses dt."""
    from tmill.errors import SceneError
    from tmill.validation.history_cases import history_impacts

    items = list(plan.history_headon + plan.history_oblique)
    try:
        rs = history_impacts(items, dt, HISTORY_CONTACT[law_name], CLAMP, scheme.scheme,
                             scheme.c0)
    except SceneError as exc:
        nan = math.nan
        return HistoryErrors(nan, nan, nan, nan, nan, refused=str(exc))
    nh = len(plan.history_headon)
    en = np.array([r.restitution_n for r in rs[:nh]]) / np.array(ref.restitution_n) - 1.0
    tc = np.array([r.contact_time for r in rs[:nh]]) / np.array(ref.contact_time) - 1.0
    et = np.array([r.restitution_t for r in rs[nh:]]) - np.array(ref.restitution_t)
    if not et.size:
        et = np.array([math.nan])
    return HistoryErrors(
        en_max=float(np.abs(en).max()), tc_max=float(np.abs(tc).max()),
        et_max=float(np.abs(et).max()), et_rms=float(np.sqrt((et**2).mean())),
        et_bias=_bias(plan.history_oblique, et) if plan.history_oblique else math.nan)


def convergence_order(dts: list[float], errors: list[float | None]) -> float:
    """The measured order p of ``errors`` ∝ dt^p: the least-squares slope of log |error|
    against log dt over the dts where the error is finite and positive (NaN with fewer than
    three)."""
    pts = [(math.log(d), math.log(e)) for d, e in zip(dts, errors, strict=True)
           if e is not None and math.isfinite(e) and e > 0]
    if len(pts) < 3:
        return math.nan
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])
