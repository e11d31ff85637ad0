"""The report's sections on each case: head-on and oblique impacts, the incline and the gas,
the drum. Each returns its markdown lines; tables read S = t_c/dt coarse to fine, as the plots
read right to left. cgs units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tmill.bench.accuracy.history import convergence_order
from tmill.bench.accuracy.plan import (
    DEFAULT,
    DEFAULT_DT,
    DRUM_STATS,
    GAMMA_N,
    GAMMA_T,
    LABELS,
    MU,
    SCHEMES,
    STIFFNESS,
)
from tmill.bench.accuracy.results import DrumRun, Results
from tmill.bench.accuracy.verdict import LEDGER_TOL, DrumComparison, TargetChoice
from tmill.validation.cases import Impact


def fmt(v: float | None, spec: str = ".1e") -> str:
    """``v`` formatted with ``spec``; "–" for None or a non-finite value."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return format(v, spec)


@dataclass(frozen=True)
class Context:
    """What every section reads: the results, t_c (s), the dts coarse to fine (s), the drum
    against its reference and the contact-level recommendation."""

    res: Results
    tc: float
    dts: list[float]
    comp: DrumComparison
    rec: dict[str, TargetChoice]


def headon_section(r: Context) -> list[str]:
    res, tc, dts = r.res, r.tc, r.dts
    L: list[str] = []
    add = L.append
    add("## Head-on collisions\n")
    add("Impacts of two discs (R = 0.05/0.05, 0.05/0.11, 0.11/0.11 cm) and of one disc on a "
        "flat wall (R = 0.05, 0.11 cm) at 10 cm/s, each with first touch at four phases within "
        "a step (0.125 … 0.875), plus 1 and 100 cm/s for the smallest pair; e_n read 60+ steps "
        "after release (Gear's higher orders relax), t_c from a quadratic through "
        "the samples around release, ξ_max from a parabola. Errors relative to the exact "
        "formulas.\n")
    for ck in res.impacts:
        add(f"**{ck}** (worst |error| / mean error of e_n over all impacts):\n")
        add("| scheme | " + " | ".join(f"S={tc / dt:.0f}" for dt in dts) + " |")
        add("|---|" + "---|" * len(dts))
        for s in SCHEMES:
            cells = []
            for dt in dts:
                x = res.impact_at(ck, s.key, dt)
                cells.append(f"{fmt(x.en_max)} / {fmt(x.en_mean, '+.1e')}" if x else "–")
            add(f"| {s.label} e_n | " + " | ".join(cells) + " |")
            cells = [fmt(x.tc_max if (x := res.impact_at(ck, s.key, dt)) else None)
                     for dt in dts]
            add(f"| {s.label} t_c | " + " | ".join(cells) + " |")
        spread = max((x.speed_spread for v in res.impacts[ck].values() for x in v.values()),
                     default=0.0)
        add(f"\nThe law is linear, so the speed cannot matter: e_n at 1, 10 and 100 cm/s agree to "
            f"{spread:.1e} (round-off) at every dt.\n")
    add("The normal force jumps at first touch (F = m_eff γ_N v₀) and, unclamped, at release "
        "(F = −m_eff γ_N v), somewhere inside a step. Sampled at whole steps, each jump would "
        "cost an impulse error of up to ~γ_N·dt·(phase), first order in dt (the dotted line "
        "γ_N dt in the plot). The crossing correction (docs/model.md) adds the missed part of "
        "the impulse at the first step after the crossing, so Gear's e_n error falls at second "
        "order and more; with the clamped force at the coarsest dt the one-step expansion of "
        "the force's kink is no longer accurate. Verlet's e_n and t_c stay first order: it "
        "evaluates the dashpot at the half-step velocity. t_c (a smooth functional) converges "
        "at Gear's high order.\n")
    return L


def _exact_limit(it: Impact, clamped: bool) -> tuple[float, str]:
    """The exact ε_t of a small-speed impact (sticking below g_t/g_n = 1, else sliding) and
    the formula's name."""
    from tmill.validation import exact

    m = 2.5 * math.pi * it.r_a ** 2
    meff = m if it.kind == "wall" else 0.5 * m
    h = exact.HeadOn(STIFFNESS, GAMMA_N, meff, it.g_n)
    if it.g_t / it.g_n < 1:
        return (exact.sticking_tangential_restitution(GAMMA_T, h.contact_time(clamped)),
                "exp(−3γ_T t_c)")
    return (exact.sliding_tangential_restitution(MU, h.restitution(clamped), it.g_n, it.g_t),
            "1 − 3μ(1+e_n)g_n/g_t")


def _limits(r: Context) -> list[str]:
    """The small-speed impacts against their exact limits, reference and engine."""
    res, plan = r.res, r.res.plan
    L: list[str] = []
    add = L.append
    add("Exact limits at small impact speed (g_n = 0.01 cm/s), reference and engine at "
        f"the default scheme and dt = {DEFAULT_DT:g} s:\n")
    add("| geometry | g_t/g_n | clamp | exact limit | RK4 reference | engine |")
    add("|---|---|---|---|---|---|")
    n_obl = len(plan.oblique)
    for ck, ref in res.reference.items():
        x = res.impact_at(ck, DEFAULT.key, DEFAULT_DT)
        eng = x.et if x else None
        for q, it in enumerate(plan.limits):
            limv, lname = _exact_limit(it, ck == "clamped")
            e_v = eng[n_obl + q] if eng else None
            add(f"| {it.kind} | {it.g_t / it.g_n:g} | {ck} | {limv:.5f} ({lname}) | "
                f"{ref.restitution_t[n_obl + q]:.5f} | {fmt(e_v, '.5f')} |")
    add("\nThe sliding limit is derived for a clamped F_N (with the unclamped force the "
        "friction cap μ|F_N| also acts during the attractive end of the contact, so the "
        "impulse is larger); the sticking limit holds for g_t/g_n → 0 (near F_N = 0 the "
        "cap vanishes and every contact slides for a sliver of time, worth ~4·10⁻⁴ at "
        "g_t/g_n = 0.01). For two discs the normal turns during contact; at g_n = 1 cm/s "
        "and g_t/g_n = 50 this already moves ε_t by ~10⁻², which is why the limits are "
        "checked at 0.01 cm/s.\n")
    return L


def _oblique_by_regime(r: Context) -> list[str]:
    """ε_t's worst error against the reference (both geometries, every touch phase) in the
    sticking and the sliding limit for each clamping, and between the limits (both
    clampings), against S, with the measured order."""
    res, plan, tc, dts = r.res, r.res.plan, r.tc, r.dts
    ratios = [it.g_t / it.g_n for it in plan.oblique]
    lo, hi = min(ratios), max(ratios)
    clamps = list(res.reference)

    def where(keep) -> list[int]:
        return [k for k, q in enumerate(ratios) if keep(q)]

    regimes = [(f"sticking (g_t/g_n = {lo:g}), {ck}", [ck], where(lambda q: q == lo))
               for ck in clamps]
    regimes += [(f"sliding (g_t/g_n = {hi:g}), {ck}", [ck], where(lambda q: q == hi))
                for ck in clamps]
    regimes.append((f"between ({lo:g} < g_t/g_n < {hi:g})", clamps,
                    where(lambda q: lo < q < hi)))
    L = ["ε_t's worst error against the reference by regime (pairs and walls, both touch "
         "phases; *order*: the least-squares slope of log |error| against log dt):\n",
         "| scheme | regime | " + " | ".join(f"S={tc / dt:.0f}" for dt in dts) + " | order |",
         "|---|---|" + "---|" * len(dts) + "---|"]
    for s in SCHEMES:
        for label, cks, idx in regimes:
            vals = []
            for dt in dts:
                errs = [abs(x.et[k] - res.reference[ck].restitution_t[k]) for ck in cks
                        if (x := res.impact_at(ck, s.key, dt)) is not None and x.et
                        for k in idx]
                vals.append(max(errs) if errs else None)
            p = convergence_order(dts, vals)
            L.append(f"| {s.label} | {label} | " + " | ".join(fmt(v) for v in vals)
                     + f" | {fmt(p, '.1f')} |")
    L.append("")
    return L


def oblique_section(r: Context) -> list[str]:
    res, plan = r.res, r.res.plan
    L: list[str] = []
    add = L.append
    add("## Oblique collisions\n")
    add("ε_t = g_t'/g_t over g_t/g_n = 0.01 … 50 at g_n = 1 cm/s (R = 0.08 cm; two discs and "
        "disc on wall; two touch phases), against an independent RK4 integration of the same "
        "law from exact first touch to bisected release "
        f"({plan.ref_steps} steps per contact, sub-stepped where the friction law "
        "switches; its uncertainty, the change when the step is doubled, is "
        + ", ".join(f"{k} {fmt(v.uncertainty)}" for k, v in res.reference.items())
        + ").\n")
    if plan.limits:
        L += _limits(r)
    L += _oblique_by_regime(r)
    add("Where a contact starts and ends the friction force jumps as the normal force does "
        "(the viscous force m_eff γ_T g_t at touch, or μ|F_N| with F_N's own jump on the "
        "Coulomb branch); the crossing correction adds the missed part of that impulse too "
        "(docs/model.md, \"Where contacts start and end\"), so where the law keeps one branch "
        "throughout, ε_t converges at second order like e_n: the sliding limit with either "
        "clamping. A contact that switches branch inside the contact, at an instant no step "
        "resolves, keeps a first-order error that is not monotone in dt: between the limits, "
        "and even at g_t/g_n = 0.01, where F_N falls to zero before release and the cap "
        "μ|F_N| drops below the viscous force for a sliver of the contact, which slides for "
        "it (clamped a floor of ~4·10⁻⁵; unclamped, where F_N passes through zero, a plateau "
        "of ~10⁻⁴ and spikes at the dts where a step lands in the sliver; "
        "at g_t/g_n = 10⁻³ the sliver is shorter, and tests/engine/test_friction_crossing.py "
        "bounds that limit by 5·10⁻⁴ at t_c/100). Each step more or less on one branch "
        "changes ε_t by up to a factor exp(±3γ_T dt) (±4.5 % at 5 µs), in a direction set by "
        "the touch phase and t_c/dt, so these errors average out over many contacts.\n")
    return L


def side_section(r: Context) -> list[str]:
    res, plan, tc, dts = r.res, r.res.plan, r.tc, r.dts
    L: list[str] = []
    add = L.append
    add("## Disc on an incline and energy drift of a conservative gas\n")
    add("Incline: two discs (R = 0.1 cm, μ = 0.1) on walls at 10° (rolls: tan θ < 3μ) and "
        "30° (slides), released from rest at their equilibrium overlap; accelerations, creep "
        "speed and spin acceleration over 0.75 × "
        f"{plan.incline_duration:g} s, relative to the exact values. Gas: "
        f"{plan.gas_n} discs (R = 0.05…0.11 cm) at ~10 cm/s in a 2 cm box, μ = 0, no "
        f"damping, {plan.gas_steps} steps; drift = least-squares slope of ΔE/E₀ per "
        "10⁵ steps (signed: + means energy is created).\n")
    add("| scheme | quantity | " + " | ".join(f"S={tc / dt:.0f}" for dt in dts) + " |")
    add("|---|---|" + "---|" * len(dts))
    for s in SCHEMES:
        if s.key not in res.incline:
            continue
        add(f"| {s.label} | incline max | " + " | ".join(
            fmt(x.max if (x := res.incline_at(s.key, dt)) else None) for dt in dts) + " |")
        add(f"| {s.label} | drift /10⁵ steps | " + " | ".join(
            fmt(x.drift_per_1e5 if (x := res.drift_at(s.key, dt)) else None, "+.1e")
            for dt in dts) + " |")
    add("\nGear with c₀ = 3/20 is not energy-conserving on undamped contacts: its "
        "amplification factor for an undamped oscillator exceeds 1 for every ω₀Δt > 0.044 "
        "(by 2.6·10⁻⁶ per step at ω₀Δt = 0.28), so energy grows slowly; c₀ = 3/16 is stable "
        "up to ω₀Δt = 0.31 and loses energy instead. With the paper's dashpot (damping ratio "
        "β/ω₀ ≥ 0.014) both are stable up to ω₀Δt ≈ 0.7, far beyond the scene's bound of "
        "0.30. Verlet is symplectic: no drift, a bounded oscillation instead. In the gas "
        "the force's slope jumps at touch (F = Yξ); without the crossing correction each "
        "undamped collision added a first-order energy error of either sign and the energy "
        "random-walked. With it (its Ḟ₀ term) the drift converges quickly as dt falls, and "
        "what is left at the coarsest steps is a systematic loss of every scheme. The "
        "incline errors are round-off: a disc under constant forces is integrated exactly "
        "by all three schemes.\n")
    return L


def _drum_stats(r: Context) -> list[str]:
    """The drum's set-up and its paper statistics against the reference."""
    plan, comp, tc = r.res.plan, r.comp, r.tc
    L: list[str] = []
    add = L.append
    add("## The drum: the paper's statistics and the energy ledger\n")
    add(f"The paper's drum (800 grains, D = 8 cm, Ω = 10 rad/s, disc masses) settled and spun "
        f"up once ({plan.prep_settle:g} s + {plan.prep_spin:g} s at the default "
        f"scheme), then carried to every scheme and dt (`carry_state`: the Nordsieck "
        f"values rescaled by (dt'/dt)^k) and run for {plan.drum_frames} frames × "
        f"{plan.frame_time:g} s = {plan.drum_frames * plan.frame_time:.2f} s ("
        f"{plan.drum_frames * plan.frame_time * 10.0 / (2 * math.pi):.3g} revolutions"
        f"), analysed with `tmill.analysis.RunStatistics` exactly as `tmill "
        f"analyze` does. The granular flow is chaotic: runs at different dt decorrelate "
        f"within milliseconds, so they can only agree statistically. The run-to-run spread σ "
        f"comes from {comp.n_seeds} realisations at the default scheme and dt that differ "
        f"only by a velocity perturbation of 10⁻⁴ cm/s (seeds); the reference is the mean of "
        f"{comp.n_ref} run(s) at dt = {plan.ref_dt:g} s (S = "
        f"{tc / plan.ref_dt:.0f}).\n")
    add("| statistic | reference | σ (one run) | " + " | ".join(
        f"{LABELS[x.scheme]} {x.dt:.2g}" for x in comp.runs) + " |")
    add("|---|---|---|" + "---|" * len(comp.runs))
    for key, lab, unit in DRUM_STATS:
        st = comp.stats[key]
        spec = ".4g"
        add(f"| {lab} {('(' + unit + ')') if unit else ''} | {fmt(st.ref_mean, spec)} | "
            f"{fmt(st.sigma, '.2g')} | " + " | ".join(
                f"{fmt(x.value[key], spec)} ({fmt(x.z[key], '+.1f')}σ)"
                for x in comp.runs) + " |")
    add("")
    return L


def _drum_ledgers(r: Context) -> list[str]:
    """The first revolution's energy ledger of every drum run."""
    L: list[str] = []
    add = L.append
    add("Energy ledger per revolution (erg): W (drum work) = ΔE_kin + ΔE_pot + ΔE_el + "
        "D_normal + D_tangential + residual, for the first revolution of each run; the "
        "residual is divided by the energy turned over, max(W, D) (W ≈ D in steady "
        "rotation), for the worst revolution of the run and for the worst single frame "
        "interval (against the mean per interval).\n")
    add("| run | W | ΔE_kin | ΔE_pot | ΔE_el | D_n | D_t | residual / W | worst frame "
        "residual / mean frame W |")
    add("|---|---|---|---|---|---|---|---|---|")
    for x in r.res.drum.runs:
        g = x.ledger
        add(f"| {LABELS[x.scheme]} dt={x.dt:.2g} seed {x.seed} | {g.wall_work:.4g}"
            f" | {g.delta_kinetic:+.3g} | {g.delta_potential:+.3g} | "
            f"{g.delta_elastic:+.3g} | {g.dissipated_normal:.4g} | "
            f"{g.dissipated_tangential:.4g} | {fmt(g.relative_residual, '+.1e')} | "
            f"{fmt(g.max_frame_residual_rel)} |")
    add("")
    return L


def _residuals(scheme: str, runs: list[DrumRun]) -> str:
    """"residual at dt, …" of ``scheme``'s seed-0 runs, largest dt first ("" if none)."""
    pairs = sorted(((x.dt, x.ledger.relative_residual) for x in runs
                    if x.scheme == scheme and x.seed == 0), reverse=True)
    return ", ".join(f"{fmt(v, '+.1e')} at {d:.3g} s" for d, v in pairs)


def _ledger_notes(r: Context) -> list[str]:
    """Why the ledgers close as they do: Gear's friction limit, its second-order residual below
    it, Verlet's first-order residual."""
    runs = list(r.res.drum.runs)
    bad = [x for x in runs if x.ledger.relative_residual is not None
           and abs(x.ledger.relative_residual) > LEDGER_TOL]
    gear_bad = sorted({f"{LABELS[x.scheme]} at {x.dt:.3g} s" for x in bad
                       if x.scheme != "verlet"})
    verlet = _residuals("verlet", runs)
    gear_ok = _residuals(DEFAULT.key, [x for x in runs if x not in bad])
    L: list[str] = []
    add = L.append
    if gear_bad:
        add("**Gear's ledger fails at large dt** (" + ", ".join(gear_bad) + "): the booked "
            "tangential dissipation is several times too large. The cause is a stability "
            "limit that the scene's bound (normal stiffness only) does not see: sticking "
            "friction is a force proportional to velocity, with rate λ = 3γ_T per contact (a "
            "multiple of it for a grain held by several sticking contacts), and Gear's "
            "predictor–corrector is stable for such a force only while λΔt < 0.164 (both "
            "c₀; Verlet, which evaluates it at the half-step velocity, up to λΔt = 2). "
            "Beyond it the friction chatters between ±μF_N: nothing blows up and no guard "
            "fires, but creep speeds and the dissipation are wrong (shown on one disc in "
            "tests/test_hard_cases.py::test_stiff_friction_limits_gear_but_not_verlet), and "
            "at 10 µs the flow itself changes (the centre-of-mass angle moves by several σ, "
            "table above). "
            "With γ_T = 3000 /s one contact reaches the limit at dt = 18 µs, a grain with "
            "three sticking contacts at ~6 µs; 7 µs is the onset, 5 µs is clear of it.\n")
    if gear_ok:
        add("**Gear's ledger residual below the friction limit is second order in dt** ("
            + gear_ok + "): the ledger books the crossing correction's whole work, its "
            "dashpot and its elastic (Ḟ₀) terms, normal and tangential (docs/model.md), so "
            "what is left is the integrator's own consistency, of either sign from seed to "
            "seed (the six realisations at the default dt in the table above).\n")
    if verlet:
        add("**Verlet's ledger residual is first order in dt** ("
            + verlet + "): it "
            "evaluates the dashpot and the friction at the half-step velocity, so what it "
            "books as dissipated differs from the energy it removes by O(dt), the same "
            "first-order error as in its contact time. No instability: its statistics stay "
            "within noise.\n")
    return L


def drum_section(r: Context) -> list[str]:
    """The drum: its paper statistics against the reference, the ledgers and what they say."""
    return _drum_stats(r) + _drum_ledgers(r) + _ledger_notes(r)


def _history_rows(r: Context, law: str) -> list[str]:
    """One law's table: per scheme e_n, t_c, ε_t worst, ε_t bias against S, and the order."""
    res, tc, dts = r.res, r.tc, r.dts
    L = ["| scheme | quantity | " + " | ".join(f"S={tc / dt:.0f}" for dt in dts) + " | order |",
         "|---|---|" + "---|" * len(dts) + "---|"]
    quantities = (("en_max", "e_n"), ("tc_max", "t_c"), ("et_max", "ε_t worst"),
                  ("et_bias", "ε_t bias"))
    for s in SCHEMES:
        if s.key not in res.history.get(law, {}):
            continue
        for q, lab in quantities:
            vals = [getattr(x, q) if (x := res.history_at(law, s.key, dt)) else None
                    for dt in dts]
            p = convergence_order(dts, vals)
            L.append(f"| {s.label} | {lab} | " + " | ".join(fmt(v) for v in vals)
                     + f" | {fmt(p, '.1f')} |")
    return L


def history_section(r: Context) -> list[str]:
    """The history laws: e_n, t_c and ε_t against dt, with the measured order."""
    from tmill.bench.accuracy.plan import HISTORY_CONTACT

    res, plan = r.res, r.res.plan
    L: list[str] = []
    add = L.append
    add("## The history laws: hooke_history and hertz_history\n")
    if res.history_meta is not None:
        m = res.history_meta
        add(f"Measured by `{m.command}` on {m.date} (tmill commit {m.commit}, "
            f"{m.elapsed_s / 60:.0f} min), added to the study above.\n")
    unc = ", ".join(f"{law} {fmt(ref.uncertainty)}" for law, ref in res.history_reference.items())
    add(f"One scene per law, scheme and dt: {len(plan.history_headon)} head-on impacts (the "
        "drum's radii, 10 cm/s) and "
        f"{len(plan.history_oblique)} oblique ones (R = 0.08 cm, two discs and disc on wall, "
        "g_n = 1 cm/s, g_t/g_n = 0.01…50), each at several touch phases; F_N clamped, k_t = "
        "2/7 of the normal stiffness, μ = 0.5: "
        + "; ".join(f"{law}: " + ", ".join(f"{k} = {v:g}" for k, v in c.items()
                                           if k != "model") for law, c in HISTORY_CONTACT.items())
        + ". e_n and t_c relative to the closed form (Hooke) or the RK4 reference "
        "(Hertz, `tmill.validation.history_reference`), ε_t absolute against the RK4 "
        f"reference ({plan.history_ref_steps} steps per contact; uncertainty, the change "
        f"when its step is doubled: {unc}). *Bias*: the worst mean of an impact's ε_t error "
        "over its touch phases. *Order*: the least-squares slope of log |error| against "
        "log dt. –: not run, or dt refused by the scene's stability bound (Hertz stiffens "
        "with the overlap; the bound takes it at 10 % of the smallest radius).\n")
    for law in res.history:
        add(f"**{law}**:\n")
        L += _history_rows(r, law)
        add("")
    add("hooke_history's normal force is the paper's, crossing correction included, so its "
        "e_n and t_c converge as in the head-on section. Hertz's force rises from zero "
        "without a jump (no correction), but its dashpot part grows as √t after touch and "
        "falls as √(t_c − t) before release, so sampling it costs an impulse error of order "
        "dt^{3/2}. Hooke's ε_t error is first order: the spring's force at release, "
        "−k_t ξ_t ≠ 0, and the switches between sticking and sliding fall between two steps, "
        "up to ½ω_t dt (ω_t² = 3k_t/m_eff for discs); its sign follows the touch phase, so "
        "the bias, the average over the phases, is much smaller. Hertz's scale √(ξ R_eff) "
        "takes its tangential force to zero at release, and its ε_t errors are smaller. "
        "Two first-order errors of one sign that the law had are gone (docs/model.md): "
        "Gear's spring as a right Riemann sum biased every sticking contact by about "
        "+½ω_t dt, several times the worst error now; and a contact that slides from touch "
        "(g_t/g_n just above μγ_N/γ_T = 1 here) stuck again a step late.\n")
    return L
