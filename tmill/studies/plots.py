"""Plots of a study from its rows (``results.csv`` or :class:`StudyResults.rows`), matplotlib Agg.

- ``power.png``: mill power draw Ω⟨τ_wall⟩ (W) against Ω/Ω_c, with block-error bars;
- ``power_curves.png`` (with a varied parameter besides Ω): the same power draw (erg/s) as one
  coloured curve per value of that parameter, each with its peak (a parabola through the
  largest point and its neighbours, :func:`tmill.studies.peaks.parabola_peak`);
- ``grinding.png`` (runs whose grains break): the top size class's specific breakage rate S₁
  (1/s, counting errors) and the breakage events per revolution against Ω/Ω_c;
- ``angles.png``: centre-of-mass angle and dynamic angle of repose against the Froude number;
- ``regimes.png``: regime map — the measured regime of each run against Fr next to the bands
  Mellmann (2001) expects for a gripping wall, and the classification criteria against Fr with
  their thresholds; with a second varied parameter, also Fr × that parameter coloured by regime.

Runs are grouped into series by the varied keys other than ``mill.omega`` and ``grains.seed``
(replicas appear as separate points). Failed runs are left out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tmill.errors import OutputError
from tmill.studies import regimes
from tmill.studies.peaks import Peak, parabola_peak

#: Keys that are the x axis or replica seeds, never a series.
AXIS_KEYS = ("mill.omega", "grains.seed")
#: Line styles of the series of one plot, in turn (their markers are coloured by regime).
LINE_STYLES = ("-", "--", ":", "-.")
#: Columns of results.csv that are not overrides (the rest, before "omega", are).
_FIRST_DERIVED = "omega"


def _num(row: dict[str, Any], key: str) -> float:
    v = row.get(key)
    try:
        return float(v) if v is not None and v != "" else math.nan
    except (TypeError, ValueError):
        return math.nan


def _override_keys(rows: Sequence[dict[str, Any]]) -> list[str]:
    keys = list(rows[0])
    stop = keys.index(_FIRST_DERIVED) if _FIRST_DERIVED in keys else len(keys)
    return [k for k in keys[:stop] if k not in ("id", "status")]


def series_keys(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Override keys that vary between the rows, other than the axis keys."""
    out = []
    for k in _override_keys(rows):
        if k in AXIS_KEYS:
            continue
        if len({repr(r.get(k)) for r in rows}) > 1:
            out.append(k)
    return out


def _groups(rows: Sequence[dict[str, Any]]) -> list[tuple[str, list[dict[str, Any]]]]:
    keys = series_keys(rows)
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        label = ", ".join(f"{k} = {_short(r.get(k))}" for k in keys)
        groups.setdefault(label, []).append(r)
    return list(groups.items())


def _short(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _figure(size: tuple[float, float]):
    from matplotlib.figure import Figure

    return Figure(figsize=size, layout="constrained")


def _regime_handles(present: Sequence[str]) -> list[Any]:
    from matplotlib.lines import Line2D

    return [Line2D([], [], ls="", marker="o", color=regimes.COLOURS[r], mec="k", mew=0.4,
                   label=r) for r in regimes.REGIMES if r in present]


def _regime_legend(ax: Any, present: Sequence[str], loc: str = "best") -> None:
    handles = _regime_handles(present)
    if handles:
        ax.legend(handles=handles, fontsize=7, loc=loc, title="measured regime",
                  title_fontsize=7)


def _sorted(rows: list[dict[str, Any]], key: str) -> list[dict[str, Any]]:
    return sorted(rows, key=lambda r: _num(r, key))


def power_figure(rows: Sequence[dict[str, Any]], title: str = ""):
    """Power draw (W) against Ω/Ω_c, one line per series, markers coloured by regime."""
    fig = _figure((5.5, 3.8))
    ax = fig.add_subplot()
    present = set()
    for label, group in _groups(rows):
        g = _sorted(group, "omega_over_omega_c")
        x = [_num(r, "omega_over_omega_c") for r in g]
        y = [_num(r, "power_draw_W") for r in g]
        e = [_num(r, "power_draw_sem") * 1e-7 for r in g]
        ax.errorbar(x, y, yerr=[0 if math.isnan(v) else v for v in e], color="0.5", lw=1,
                    capsize=2, zorder=1, label=label or None)
        for r, xi, yi in zip(g, x, y, strict=True):
            reg = str(r.get("regime") or "unknown")
            present.add(reg)
            ax.plot(xi, yi, "o", color=regimes.COLOURS.get(reg, "k"), ms=6, zorder=2)
    ax.axvline(1.0, color="k", ls=":", lw=0.8)
    ax.text(1.0, 0.98, " Ω = Ω_c", transform=ax.get_xaxis_transform(), va="top", fontsize=7)
    ax.set_xlabel("Ω / Ω_c")
    ax.set_ylabel("power draw Ω⟨τ_wall⟩ (W)")
    ax.set_ylim(bottom=0)
    ax.set_title(f"{title}: mill power draw" if title else "mill power draw", fontsize=9)
    oc = {round(_num(r, "omega_c"), 9) for r in rows if math.isfinite(_num(r, "omega_c"))}
    if len(oc) == 1:  # one drum: Ω in rad/s on top
        w = oc.pop()
        top = ax.secondary_xaxis("top", functions=(lambda x: x * w, lambda o: o / w))
        top.set_xlabel(f"Ω (rad/s), Ω_c = {w:.4g} rad/s", fontsize=8)
        top.tick_params(labelsize=7)
    _regime_legend(ax, sorted(present), loc="upper left")
    if any(label for label, _ in _groups(rows)):
        fig.legend(fontsize=7, loc="outside lower center")
    return fig


def power_peaks(rows: Sequence[dict[str, Any]]) -> list[tuple[str, Peak]]:
    """``(series label, peak)`` of the power draw (erg/s) against Ω/Ω_c for each series with at
    least one finite point, in the order of the rows."""
    out = []
    for label, group in _groups(rows):
        x = [_num(r, "omega_over_omega_c") for r in group]
        y = [_num(r, "power_draw") for r in group]
        if any(math.isfinite(a) and math.isfinite(b) for a, b in zip(x, y, strict=True)):
            out.append((label, parabola_peak(x, y)))
    return out


def power_curves_figure(rows: Sequence[dict[str, Any]], title: str = ""):
    """Power draw Ω⟨τ_wall⟩ (erg/s, mW on the right) against Ω/Ω_c, one coloured curve per
    series (the varied keys other than Ω and the seed, e.g. the number of lifter bars), with
    block-error bars and each curve's peak: the parabola's vertex, its x error bar the grid
    spacing there (an open marker where the largest point is at an end of the grid)."""
    fig = _figure((5.5, 4.0))
    ax = fig.add_subplot()
    peaks = dict(power_peaks(rows))
    for n, (label, group) in enumerate(_groups(rows)):
        colour = f"C{n % 10}"
        g = _sorted(group, "omega_over_omega_c")
        x = [_num(r, "omega_over_omega_c") for r in g]
        y = [_num(r, "power_draw") for r in g]
        e = [_num(r, "power_draw_sem") for r in g]
        pk = peaks.get(label)
        name = label or "power draw"
        if pk is not None:
            at = f"{pk.x:.2f} ± {pk.spacing:.2g}" if pk.bracketed else f"≥ {pk.x:.3g}"
            name += f" (peak at {at} Ω_c)"
        ax.errorbar(x, y, yerr=[0 if math.isnan(v) else abs(v) for v in e], color=colour, lw=1.2,
                    marker="o", ms=4, capsize=2, label=name)
        if pk is not None:
            ax.errorbar([pk.x], [pk.y], xerr=[pk.spacing if pk.bracketed else 0.0],
                        color=colour, marker="v", ms=8, mfc=colour if pk.bracketed else "w",
                        mec="k", mew=0.6, capsize=3, lw=0, elinewidth=1, zorder=3)
    ax.axvline(1.0, color="k", ls=":", lw=0.8)
    # At the foot of the line: the curves' peaks crowd its top.
    ax.text(1.0, 0.02, " Ω = Ω_c", transform=ax.get_xaxis_transform(), va="bottom", fontsize=7)
    ax.set_xlabel("Ω / Ω_c")
    ax.set_ylabel("power draw Ω⟨τ_wall⟩ (erg/s)")
    ax.set_ylim(bottom=0)
    # 1 erg/s = 1e-7 W = 1e-4 mW.
    right = ax.secondary_yaxis("right", functions=(lambda p: p * 1e-4, lambda m: m * 1e4))
    right.set_ylabel("mW", fontsize=8)
    right.tick_params(labelsize=7)
    ax.set_title(f"{title}: power draw (▼ peak, parabola through the top three points)"
                 if title else "power draw (▼ peak, parabola through the top three points)",
                 fontsize=9)
    fig.legend(fontsize=7, loc="outside lower center")
    return fig


def angles_figure(rows: Sequence[dict[str, Any]], title: str = ""):
    """Centre-of-mass angle and dynamic angle of repose (degrees) against Fr (log axis);
    centrifuging runs are shaded, not plotted."""
    fig = _figure((5.5, 3.8))
    ax = fig.add_subplot()
    # A centrifuged charge has no free surface, and its centre of mass sits near the axis:
    # neither angle means anything there, so those runs are shaded instead of plotted.
    ring = [_num(r, "froude") for r in rows if r.get("regime") == "centrifuging"]
    if ring:
        ax.axvspan(min(ring) / 1.1, max(ring) * 1.1, color=regimes.COLOURS["centrifuging"],
                   alpha=0.15, lw=0)
        ax.text(math.sqrt(min(ring) * max(ring)), 0.12, "centrifuging:\nno free surface",
                transform=ax.get_xaxis_transform(), ha="center", va="center", fontsize=7)
    for label, group in _groups([r for r in rows if r.get("regime") != "centrifuging"]):
        g = _sorted(group, "froude")
        x = [_num(r, "froude") for r in g]
        suffix = f" ({label})" if label else ""
        for key, marker, name in (("com_angle_deg", "o", "centre-of-mass angle"),
                                  ("repose_angle_deg", "s", "dynamic angle of repose")):
            y = [_num(r, key) for r in g]
            ax.plot(x, y, "-", color="0.6", lw=1, zorder=1)
            for r, xi, yi in zip(g, x, y, strict=True):
                reg = str(r.get("regime") or "unknown")
                ax.plot(xi, yi, marker, color=regimes.COLOURS.get(reg, "k"), ms=6, zorder=2,
                        mec="k", mew=0.4)
            ax.plot([], [], marker, color="w", mec="k", label=name + suffix)
    ax.set_xscale("log")
    ax.axvline(1.0, color="k", ls=":", lw=0.8)
    ax.set_xlabel("Froude number Fr = Ω²(D/2)/g")
    ax.set_ylabel("angle (degrees)")
    ax.set_title(f"{title}: bed angles" if title else "bed angles", fontsize=9)
    _ratio_axis(ax)
    present = sorted({str(r.get("regime") or "unknown") for r in rows})
    fig.legend(handles=ax.get_legend_handles_labels()[0] + _regime_handles(present),
               fontsize=7, loc="outside lower center", ncol=3)
    return fig


def _ratio_axis(ax: Any) -> None:
    """A top axis Ω/Ω_c = √Fr over a Froude-number axis (Fr = (Ω/Ω_c)² by definition)."""
    import numpy as np

    top = ax.secondary_xaxis("top", functions=(lambda f: np.sqrt(np.maximum(f, 0)),
                                               lambda r: np.square(r)))
    top.set_xlabel("Ω / Ω_c", fontsize=8)
    ticks = [0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 1.3, 2.0, 3.0]
    top.set_xticks(ticks, labels=[f"{t:g}" for t in ticks])
    top.tick_params(labelsize=7)


def regime_figure(rows: Sequence[dict[str, Any]], title: str = ""):
    """The regime map: measured vs expected regimes along Fr, and the criteria with thresholds."""
    extra = series_keys(rows)
    panels = 3 if extra else 2
    fig = _figure((8.0, 2.4 + 2.4 * (panels - 1)))
    axes = fig.subplots(panels, 1, sharex=True,
                        height_ratios=[1.0, 2.2] + ([2.2] if extra else []))
    fr = [_num(r, "froude") for r in rows]
    finite = [f for f in fr if math.isfinite(f) and f > 0]
    lo = min(finite) / 2 if finite else 1e-3
    hi = max(finite) * 2 if finite else 10.0

    # Strip: expected bands (top half) and measured regimes (bottom half).
    ax = axes[0]
    # The bands overlap (rolling/cascading); neighbours go in alternate lanes.
    for n, (k, (a, b)) in enumerate(regimes.MELLMANN_BANDS.items()):
        a, b = max(a, lo), min(b, hi)
        if a < b:
            y0 = 0.55 if n % 2 else 0.77
            ax.axvspan(a, b, ymin=y0, ymax=y0 + 0.2, color=regimes.COLOURS[k], alpha=0.45,
                       lw=0)
            ax.text(math.sqrt(a * b), y0 + 0.1, k, ha="center", va="center", fontsize=6,
                    transform=ax.get_xaxis_transform())
    for r, f in zip(rows, fr, strict=True):
        reg = str(r.get("regime") or "unknown")
        if math.isfinite(f) and f > 0:
            ax.plot(f, 0.25, "o", color=regimes.COLOURS.get(reg, "k"), ms=7, mec="k", mew=0.4)
    ax.set_ylim(0, 1)
    ax.set_yticks([0.25, 0.78], ["measured", "Mellmann 2001\n(gripping wall)"], fontsize=7)
    ax.set_xscale("log")
    ax.set_xlim(lo, hi)
    ax.set_title(f"{title}: regime map" if title else "regime map", fontsize=9)
    _ratio_axis(ax)
    fig.legend(handles=_regime_handles(sorted({str(r.get("regime") or "unknown") for r in rows})),
               fontsize=7, loc="outside right upper", title="measured", title_fontsize=7)

    # Criteria against Fr.
    ax = axes[1]
    crit = (("airborne_fraction", "grains in free flight", regimes.CATARACT_AIRBORNE, "C1"),
            ("contact_free_fraction", "grains without contact", None, "C8"),
            ("corotating_fraction", "grains co-rotating with the drum",
             regimes.CENTRIFUGE_COROTATING, "C3"),
            ("wall_speed_ratio", "wall grains' speed / wall speed", regimes.SLIP_MAX, "C5"),
            ("surface_bow", "surface bow", regimes.CASCADE_BOW, "C0"),
            ("com_radius_fraction", "|centre of mass| / (D/2)", regimes.CENTRIFUGE_COM, "C7"))
    order = sorted(range(len(rows)), key=lambda i: fr[i])
    for key, name, thr, colour in crit:
        y = [_num(rows[i], key) for i in order]
        ax.plot([fr[i] for i in order], y, "o-", color=colour, ms=3, lw=1, label=name)
        if thr is not None:
            ax.axhline(thr, color=colour, ls="--", lw=0.7)
    ax.set_ylabel("criterion (dashed: its threshold)", fontsize=8)
    ax.set_yscale("symlog", linthresh=0.01)
    ax.set_ylim(0, 1.5)
    fig.legend(handles=ax.get_legend_handles_labels()[0], fontsize=7, loc="outside right lower",
               title="criteria", title_fontsize=7)
    if not extra:
        ax.set_xlabel("Froude number Fr = Ω²(D/2)/g")
        return fig

    ax = axes[2]
    key = extra[0]
    for r, f in zip(rows, fr, strict=True):
        reg = str(r.get("regime") or "unknown")
        ax.plot(f, _num(r, key), "o", color=regimes.COLOURS.get(reg, "k"), ms=7, mec="k", mew=0.4)
    ax.set_ylabel(key)
    ax.set_xlabel("Froude number Fr = Ω²(D/2)/g")
    return fig


def grinding_figure(rows: Sequence[dict[str, Any]], title: str = ""):
    """S₁ of the top size class (1/s) and breakage events per revolution against Ω/Ω_c, one
    line per series, markers coloured by regime."""
    fig = _figure((8.5, 3.6))
    axes = fig.subplots(1, 2)
    present = set()
    panels = (("grinding.rate_top", "grinding.rate_top_err", "S₁, top size class (1/s)"),
              ("grinding.events_per_revolution", None, "breakage events per revolution"))
    for ax, (key, err, ylabel) in zip(axes, panels, strict=True):
        for k, (label, group) in enumerate(_groups(rows)):
            g = _sorted(group, "omega_over_omega_c")
            x = [_num(r, "omega_over_omega_c") for r in g]
            y = [_num(r, key) for r in g]
            e = [_num(r, err) if err else 0.0 for r in g]
            ax.errorbar(x, y, yerr=[0.0 if math.isnan(v) else v for v in e], color="0.45",
                        ls=LINE_STYLES[k % len(LINE_STYLES)], lw=1, capsize=2, zorder=1,
                        label=(label or None) if ax is axes[0] else None)
            for r, xi, yi in zip(g, x, y, strict=True):
                reg = str(r.get("regime") or "unknown")
                present.add(reg)
                ax.plot(xi, yi, "o", color=regimes.COLOURS.get(reg, "k"), ms=5, zorder=2)
        ax.axvline(1.0, color="k", ls=":", lw=0.8)
        ax.set_xlabel("Ω / Ω_c")
        ax.set_ylabel(ylabel)
        ax.set_ylim(bottom=0)
    _regime_legend(axes[0], sorted(present), loc="upper left")
    fig.suptitle(f"{title}: grinding rate" if title else "grinding rate", fontsize=9)
    if any(label for label, _ in _groups(rows)):
        fig.legend(fontsize=7, loc="outside lower center")
    return fig


def draw_study_plots(rows: Sequence[dict[str, Any]], directory: str | Path,
                     title: str = "") -> list[Path]:
    """Write power.png, angles.png and regimes.png for the complete rows (power_curves.png
    when a parameter besides Ω varies, grinding.png when the grains break); returns the
    paths."""
    rows = [r for r in rows if r.get("status") == "complete"]
    if not rows:
        return []
    d = Path(directory)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{d}: cannot create the plot folder ({exc.strerror or exc})") from None
    out = []
    plots = [("power", power_figure), ("angles", angles_figure), ("regimes", regime_figure)]
    if series_keys(rows):
        plots.insert(1, ("power_curves", power_curves_figure))
    if any(math.isfinite(_num(r, "grinding.events")) for r in rows):
        plots.append(("grinding", grinding_figure))
    for name, make in plots:
        fig = make(rows, title)
        p = d / f"{name}.png"
        fig.savefig(p, dpi=130)
        out.append(p)
    return out
