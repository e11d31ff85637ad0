"""The report's figures (PNG, 130 dpi, matplotlib's Agg backend): errors against cost.

Cost on the x axes is wall seconds per simulated second of the 800-grain drum; S = t_c/dt
labels the points where useful. Errors as in :mod:`tmill.bench.accuracy.verdict`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from tmill.bench.accuracy.plan import (
    DEFAULT,
    DEFAULT_DT,
    DRUM_STATS,
    GAMMA_N,
    GAMMA_T,
    MU,
    SCHEMES,
    STIFFNESS,
)
from tmill.bench.accuracy.results import Results
from tmill.bench.accuracy.verdict import DrumComparison, drum_comparison

COLOURS = {"gear5-c3_16": "tab:blue", "gear5-c3_20": "tab:orange", "verlet": "tab:green"}
Getter = Callable[[str, float], "float | None"]  # (scheme key, dt) → error, None if not run


def _field(record: Any, name: str) -> Any:
    """``record.name``, None for a missing record."""
    return None if record is None else getattr(record, name)


def _series(res: Results, key: str, dts: list[float],
            f: Callable[[float], float | None]) -> tuple[list[float], list[float], list[float]]:
    """(cost, error, S) of scheme ``key`` at the dts where both are known and the error > 0."""
    xs, ys, ss = [], [], []
    for dt in dts:
        c = res.cost_at(key, dt)
        y = f(dt)
        if c is None or y is None or not math.isfinite(y) or y <= 0:
            continue
        xs.append(c.s_per_sim_s)
        ys.append(y)
        ss.append(res.meta.tc / dt)
    return xs, ys, ss


def _ticks(ax: Any) -> None:
    """Plain decade labels on log axes: matplotlib's minor labels (3×10⁰ 4×10⁰ …) collide."""
    from matplotlib.ticker import NullFormatter

    for axis in (ax.xaxis, ax.yaxis):
        if axis.get_scale() == "log":
            axis.set_minor_formatter(NullFormatter())


def _style(ax: Any) -> None:
    ax.grid(True, which="both", alpha=0.3)
    ax.tick_params(labelsize=7)
    _ticks(ax)


def _loglog(ax: Any, res: Results, dts: list[float], getter: Getter, title: str,
            ylabel: str, annotate: bool = False) -> None:
    """Error against cost, one line per scheme; ``annotate`` labels the points with S."""
    for s in SCHEMES:
        xs, ys, ss = _series(res, s.key, dts, lambda dt, s=s: getter(s.key, dt))
        if not xs:
            continue
        ax.loglog(xs, ys, "o-", color=COLOURS[s.key], label=s.label, ms=4)
        if annotate:
            for x, y, sv in zip(xs, ys, ss, strict=True):
                ax.annotate(f"{sv:.0f}", (x, y), fontsize=6, xytext=(2, 2),
                            textcoords="offset points", color=COLOURS[s.key])
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("cost: wall s per simulated s (800-grain drum)", fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    _style(ax)


def _save(fig: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _plot_cost(plt: Any, out: Path, res: Results, dts: list[float]) -> None:
    """µs per step and wall s per simulated s against S."""
    tc = res.meta.tc
    fig, axs = plt.subplots(1, 2, figsize=(9, 3.6))
    for s in SCHEMES:
        pts = [(dt, res.cost_at(s.key, dt)) for dt in dts]
        pts = [(dt, c) for dt, c in pts if c is not None]
        if not pts:
            continue
        axs[0].semilogx([tc / dt for dt, _ in pts], [c.us_per_step for _, c in pts], "o-",
                        color=COLOURS[s.key], label=s.label, ms=4)
        axs[1].loglog([tc / dt for dt, _ in pts], [c.s_per_sim_s for _, c in pts], "o-",
                      color=COLOURS[s.key], label=s.label, ms=4)
    axs[0].set_ylabel("µs per step", fontsize=8)
    axs[1].set_ylabel("wall s per simulated s", fontsize=8)
    for ax in axs:
        ax.set_xlabel(f"steps per contact  t_c/dt  (t_c = {tc:.3g} s)", fontsize=8)
        _style(ax)
    axs[0].legend(fontsize=7)
    fig.suptitle("Cost of the 800-grain drum at Ω = 10 rad/s", fontsize=10)
    _save(fig, out / "cost.png")


def _plot_headon(plt: Any, out: Path, res: Results, dts: list[float]) -> None:
    """Worst head-on e_n, t_c, ξ_max errors against cost, one row per clamp."""
    clamps = list(res.impacts)
    fig, axs = plt.subplots(len(clamps), 3, figsize=(11, 3.3 * len(clamps)), squeeze=False)
    for row, ck in enumerate(clamps):
        for col, (q, lab) in enumerate((("en_max", "e_n"), ("tc_max", "t_c"),
                                        ("xi_max", "ξ_max"))):
            ax = axs[row, col]
            _loglog(ax, res, dts, lambda key, dt, q=q, ck=ck: _field(res.impact_at(ck, key, dt), q),
                    f"head-on {lab}, {ck}: worst |relative error|", "|error|",
                    annotate=(col == 0 and row == 0))
            if q == "en_max":
                # Plain sampling of the force's jump at touch would give a first-order e_n
                # error bounded by about γ_N dt: the line shows what the crossing correction
                # removes.
                xs = [c.s_per_sim_s for dt in dts if (c := res.cost_at(DEFAULT.key, dt))]
                gs = [GAMMA_N * dt for dt in dts if res.cost_at(DEFAULT.key, dt)]
                if xs:
                    ax.loglog(xs, gs, "k:", lw=1, label="γ_N dt")
            ax.legend(fontsize=6)
    _save(fig, out / "headon.png")


def _oblique_restitution(ax: Any, res: Results) -> None:
    """ε_t against g_t/g_n: the reference, the engine at the default, the exact limits."""
    from tmill.validation import exact

    obl = res.plan.oblique
    for ck, ls in (("unclamped", "-"), ("clamped", "--")):
        ref = res.reference.get(ck)
        if ref is None:
            continue
        for kind, mk in (("pair", "o"), ("wall", "s")):
            sel = [q for q, it in enumerate(obl) if it.kind == kind and it.phase == obl[0].phase]
            x = [obl[q].g_t / obl[q].g_n for q in sel]
            ax.semilogx(x, [ref.restitution_t[q] for q in sel], ls, color="k", lw=0.8,
                        label=f"RK4 reference, {kind}, {ck}")
            eng = _field(res.impact_at(ck, DEFAULT.key, DEFAULT_DT), "et")
            if eng:
                ax.semilogx(x, [eng[q] for q in sel], mk, color=COLOURS[DEFAULT.key], ms=3,
                            mfc="none" if ck == "clamped" else None,
                            label=f"{DEFAULT.label} dt={DEFAULT_DT:g}, {kind}, {ck}")
    r08 = 0.08
    m = 2.5 * math.pi * r08**2
    for meff in (0.5 * m, m):
        h = exact.HeadOn(STIFFNESS, GAMMA_N, meff, 1.0)
        ax.axhline(exact.sticking_tangential_restitution(GAMMA_T, h.contact_time()),
                   color="grey", lw=0.6, ls=":")
        xr = np.geomspace(3.0, 50.0, 40)  # the sliding limit is ≥ 0 only from ~3μ(1+e_n)
        ax.semilogx(xr, exact.sliding_tangential_restitution(MU, h.restitution(True), 1.0, xr),
                    ":", color="grey", lw=0.6)
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("g_t / g_n  (g_n = 1 cm/s, R = 0.08 cm)", fontsize=8)
    ax.set_ylabel("ε_t = g_t' / g_t", fontsize=8)
    ax.set_title("Tangential restitution; dotted: exact limits", fontsize=9)
    ax.legend(fontsize=5, ncol=2)
    _style(ax)


def _plot_oblique(plt: Any, out: Path, res: Results, dts: list[float]) -> None:
    """ε_t against g_t/g_n, and its worst error against cost."""
    fig, axs = plt.subplots(1, 2, figsize=(11, 3.8))
    _oblique_restitution(axs[0], res)
    _loglog(axs[1], res, dts, lambda key, dt: max(
        (_field(res.impact_at(ck, key, dt), "et_max") or 0.0) for ck in res.impacts),
        "oblique: max |ε_t − reference| over g_t/g_n, both geometries and clamps", "|error|")
    unc = max(v.uncertainty for v in res.reference.values())
    axs[1].axhline(max(unc, 1e-12), color="k", ls=":", lw=0.8, label="reference uncertainty")
    axs[1].legend(fontsize=6)
    _save(fig, out / "oblique.png")


def _plot_side(plt: Any, out: Path, res: Results, dts: list[float]) -> None:
    """The incline's worst error and the gas's |drift| against cost."""
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.6))
    _loglog(axs[0], res, dts, lambda key, dt: _field(res.incline_at(key, dt), "max"),
            "disc on incline (roll 10°, slide 30°, μ = 0.1): worst |rel. error|", "|error|")
    _loglog(axs[1], res, dts, lambda key, dt: abs(
        _field(res.drift_at(key, dt), "drift_per_1e5") or 0.0),
        "conservative gas: |energy drift| per 10⁵ steps", "|ΔE/E| per 10⁵ steps")
    for ax in axs:
        ax.legend(fontsize=6)
    _save(fig, out / "incline_drift.png")


def _plot_history(plt: Any, out: Path, res: Results, dts: list[float]) -> None:
    """The history laws' worst errors against S = t_c/dt: one row per law; e_n, t_c, and ε_t
    (worst: solid, bias: dashed)."""
    laws = list(res.history)
    fig, axs = plt.subplots(len(laws), 3, figsize=(11, 3.2 * len(laws)), squeeze=False)
    tc = res.meta.tc
    panels = ((("en_max", "-"),), (("tc_max", "-"),), (("et_max", "-"), ("et_bias", "--")))
    titles = ("head-on e_n: worst |rel. error|", "head-on t_c: worst |rel. error|",
              "oblique ε_t: worst (—) and bias (--)")
    for row, law in enumerate(laws):
        for col, fields_ in enumerate(panels):
            ax = axs[row, col]
            for s in SCHEMES:
                for name, ls in fields_:
                    pts = [(tc / dt, _field(res.history_at(law, s.key, dt), name)) for dt in dts]
                    pts = [(x, y) for x, y in pts if y is not None and math.isfinite(y) and y > 0]
                    if pts:
                        ax.loglog(*zip(*sorted(pts), strict=True), "o" + ls, ms=3,
                                  color=COLOURS[s.key], label=s.label if ls == "-" else None)
            ax.set_title(f"{law}: {titles[col]}", fontsize=9)
            ax.set_xlabel(f"S = t_c/dt (t_c = {tc:.3g} s)", fontsize=8)
            _style(ax)
        axs[row, 0].legend(fontsize=6)
    _save(fig, out / "history.png")


def _drum_stat(ax: Any, res: Results, comp: DrumComparison, key: str, label: str,
               unit: str) -> None:
    """One paper statistic against cost, with the reference ± 2σ band."""
    st = comp.stats[key]
    for s in SCHEMES:
        pts = [(r.dt, r.value[key]) for r in comp.runs if r.scheme == s.key
               and r.value[key] is not None]
        pts = [(res.cost_at(s.key, dt), v) for dt, v in pts]
        pts = [(c.s_per_sim_s, v) for c, v in pts if c]
        if pts:
            pts.sort()
            ax.semilogx(*zip(*pts, strict=True), "o-", color=COLOURS[s.key], ms=4,
                        label=s.label)
    mu, sg = st.ref_mean, st.sigma
    if math.isfinite(mu):
        ax.axhline(mu, color="k", lw=1, label=f"reference dt = {res.plan.ref_dt:g}")
        if math.isfinite(sg):
            ax.axhspan(mu - 2 * sg, mu + 2 * sg, color="k", alpha=0.1,
                       label="± 2σ (seed spread)")
    for v in st.ref_values:
        ax.axhline(v, color="k", lw=0.5, ls=":")
    ax.set_title(f"{label}" + (f" ({unit})" if unit else ""), fontsize=9)
    ax.set_xlabel("cost: wall s per simulated s", fontsize=8)
    _style(ax)


def _drum_ledger(ax: Any, res: Results, comp: DrumComparison) -> None:
    """|ledger residual| of the worst revolution against cost."""
    for s in SCHEMES:
        pts = [(r.dt, abs(r.ledger or 0.0)) for r in comp.runs if r.scheme == s.key]
        pts = [(res.cost_at(s.key, dt), v) for dt, v in pts]
        pts = sorted((c.s_per_sim_s, v) for c, v in pts if c and v > 0)
        if pts:
            ax.loglog(*zip(*pts, strict=True), "o-", color=COLOURS[s.key], ms=4, label=s.label)
    ax.set_title("energy ledger: |W − ΔE − D| / W, worst revolution", fontsize=9)
    ax.set_xlabel("cost: wall s per simulated s", fontsize=8)
    _style(ax)


def _plot_drum(plt: Any, out: Path, res: Results, comp: DrumComparison) -> None:
    """The five paper statistics and the ledger against cost."""
    fig, axs = plt.subplots(2, 3, figsize=(12, 6.4))
    for ax, (key, label, unit) in zip(axs.flat, DRUM_STATS, strict=False):
        _drum_stat(ax, res, comp, key, label, unit)
    axs.flat[0].legend(fontsize=6)
    _drum_ledger(axs.flat[5], res, comp)
    turns = res.plan.drum_frames * res.plan.frame_time * 10.0 / (2 * math.pi)
    fig.suptitle(f"800-grain drum, Ω = 10 rad/s, {turns:.2g} revolutions per run; band: "
                 "reference ± 2σ (one run)", fontsize=10)
    _save(fig, out / "drum.png")


def write_plots(out: Path, res: Results) -> list[str]:
    """All figures of the report into ``out``; returns their file names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dts = sorted(res.plan.dts)
    _plot_cost(plt, out, res, dts)
    names = ["cost.png"]
    if res.impacts:
        _plot_headon(plt, out, res, dts)
        names.append("headon.png")
    if res.reference and res.plan.oblique:
        _plot_oblique(plt, out, res, dts)
        names.append("oblique.png")
    if res.incline:
        _plot_side(plt, out, res, dts)
        names.append("incline_drift.png")
    if res.history:
        _plot_history(plt, out, res, dts)
        names.append("history.png")
    comp = drum_comparison(res)
    if comp.runs:
        _plot_drum(plt, out, res, comp)
        names.append("drum.png")
    return names
