"""The paper's figures from :class:`~tmill.analysis.statistics.RunStatistics` results (matplotlib).

Plot functions take a result and an optional ``ax`` and return the ``ax``; ``figure*`` functions
build whole figures for one or several runs (regimes side by side, shared axes and colour scales);
:func:`draw_figures` writes them all as PNG and PDF. Figures are pyplot-free
:class:`matplotlib.figure.Figure` objects (rendered by Agg on save): no global state, no display.

Numbering follows the paper: fig. 1 snapshots, fig. 2 chain-length frequency (left) and mean
maximal pressure vs L (right), fig. 3 grains per chain with P_i > P vs L, figs. 4–6 time-averaged
maps (one figure per run), plus ``pressure_ratio`` (P_i/P_i^(av) of chain members).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tmill.analysis.chains import PAPER_RULE, ChainRule, ForceChains
from tmill.analysis.pressure import grain_pressure
from tmill.errors import OutputError

if TYPE_CHECKING:  # pragma: no cover
    from tmill.analysis.statistics import RunStatistics
    from tmill.frame import Frame

__all__ = [
    "above_plot", "draw_figures", "figure1", "figure2", "figure3", "figure_maps",
    "frequency_plot", "map_plot", "max_pressure_plot", "ratio_plot", "regime_label",
]

#: Cells with fewer grain-frames than this are left blank in the mean-pressure maps (a mean of
#: one or two samples is noise, not a time average).
MIN_SAMPLES = 3
FORMATS = ("png", "pdf")


def _figure(figsize: tuple[float, float]) -> Any:
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained")


def _ax(ax: Any) -> Any:
    return _figure((4.5, 3.5)).add_subplot() if ax is None else ax


def regime_label(stats: RunStatistics) -> str:
    """``"Ω = 2 rad/s"`` (plus the scene name when there is no drum speed)."""
    if stats.drum_diameter:
        return f"Ω = {stats.drum_omega_scene:g} rad/s"
    return stats.scene_name or Path(stats.path).stem


def frequency_plot(stats: RunStatistics, ax: Any = None, fit: bool = True) -> Any:
    """Fig. 2 left: chains of length L per frame (log scale) and the fitted exponential."""
    ax = _ax(ax)
    t = stats.length_table
    seen = t["chains"] > 0
    ax.semilogy(t["L"][seen], t["per_frame"][seen], "o", ms=4, color="C0", label="measured")
    d = stats.chain_length_decay
    if fit and d["decays"]:
        L = np.linspace(d["L_min"], d["L_max"], 50)  # drawn over the fitted range only
        ax.semilogy(L, d["A"] * np.exp(-L / d["L0"]), "-", color="C3", lw=1,
                    label=f"fit exp(−L/L₀), L₀ = {d['L0']:.2f} ± {d['L0_err']:.2f}")
        ax.legend(fontsize=7, loc="upper right")
    ax.set_xlabel("chain length L (grains)")
    ax.set_ylabel("frequency (chains of length L per frame)")
    return ax


def max_pressure_plot(stats: RunStatistics, ax: Any = None) -> Any:
    """Fig. 2 right: mean over chains of the maximal pressure in a chain vs L (± s.e.m.)."""
    ax = _ax(ax)
    t = stats.length_table
    seen = t["chains"] >= 1
    err = np.nan_to_num(t["max_pressure_sem"][seen])
    ax.errorbar(t["L"][seen], t["max_pressure_mean"][seen], yerr=err, fmt="o", ms=4,
                capsize=2, color="C0")
    ax.set_xlabel("chain length L (grains)")
    ax.set_ylabel("mean max. pressure in chain (dyn)")
    return ax


def above_plot(stats: RunStatistics, ax: Any = None) -> Any:
    """Fig. 3: mean number of grains per chain with P_i > P vs L, one curve per level P."""
    ax = _ax(ax)
    t = stats.length_table
    seen = t["chains"] >= 1
    for q, lev in enumerate(stats.levels):
        ax.plot(t["L"][seen], t[f"above_{lev:g}"][seen], "o-", ms=3, lw=1, color=f"C{q}",
                label=f"P = {lev:g} dyn")
    ax.set_xlabel("chain length L (grains)")
    ax.set_ylabel("grains with $P_i > P$ (per chain)")
    ax.legend(fontsize=7, loc="upper left")
    return ax


def ratio_plot(stats: RunStatistics, ax: Any = None, color: str = "C0",
               label: str | None = None) -> Any:
    """Histogram of P_i / P_i^(av) over chain-member grain-frames (log–log)."""
    from tmill.analysis.statistics import RATIO_EDGES

    ax = _ax(ax)
    hist, edges = np.histogram(stats.pressure_ratio, bins=RATIO_EDGES)
    density = hist / max(hist.sum(), 1)
    ax.stairs(density, edges, color=color, label=label)
    ax.set_xscale("log")
    if (density > 0).any():  # an empty histogram cannot go on a log axis
        ax.set_yscale("log")
    ax.set_xlabel("$P_i / P_i^{(av)}$ (chain members; dimensionless)")
    ax.set_ylabel("fraction of chain grain-frames")
    return ax


def map_plot(
    stats: RunStatistics,
    field: str,
    ax: Any = None,
    vmin: float = 0.0,
    vmax: float | None = None,
    cmap: str = "jet",
    label: str | None = None,
    colorbar: bool = True,
) -> Any:
    """One time-averaged map of ``stats.maps`` (e.g. ``"mean_pressure_chain"``,
    ``"high_density_nonchain"``) in the lab frame, with the drum outline; returns ``ax``."""
    from matplotlib.patches import Circle

    ax = _ax(ax)
    m = stats.maps
    data = np.array(getattr(m, field), dtype=np.float64)
    if field.startswith("mean_pressure_"):
        kind = field.rsplit("_", 1)[1]
        data[getattr(m, f"samples_{kind}") < MIN_SAMPLES] = np.nan
    else:
        data[~m.visited] = np.nan
    im = ax.imshow(data, origin="lower", extent=m.extent, cmap=cmap, vmin=vmin, vmax=vmax,
                   interpolation="nearest")
    if stats.drum_diameter:
        ax.add_patch(Circle((0, 0), 0.5 * stats.drum_diameter, fill=False, lw=1, color="k"))
    ax.set_aspect("equal")
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    if colorbar:
        ax.figure.colorbar(im, ax=ax, label=label or field, shrink=0.85)
    return ax


def _shared_max(values: list[np.ndarray], q: float = 99.0) -> float:
    """A colour-scale top shared by several maps: the q-th percentile of their finite cells (the
    maximum itself is usually one noisy cell)."""
    finite = [v[np.isfinite(v)] for v in values]
    finite = [v for v in finite if v.size]
    if not finite:
        return 1.0
    top = float(np.percentile(np.concatenate(finite), q))
    return top if top > 0 else 1.0


def figure1(frames: Sequence[Frame], labels: Sequence[str], rule: ChainRule = PAPER_RULE,
            pressure_walls: bool = True) -> Any:
    """Fig. 1: snapshots (pressure colours, chain bonds by ``rule``; P_i with or without the
    wall contacts) of one frame per run, side by side; the colour scale tops at 5× the rule's
    threshold (dyn)."""
    fig = _figure((4.6 * len(frames), 4.2))
    axes = fig.subplots(1, len(frames), squeeze=False)[0]
    for ax, frame, label in zip(axes, frames, labels, strict=True):
        shown = replace(frame, pressure=grain_pressure(frame.pressure, frame.contacts,
                                                       pressure_walls))
        ForceChains.of(rule).compute_frame(shown).plot(ax, vmax=5.0 * rule.threshold)
        if frame.drum_diameter:
            from matplotlib.patches import Circle

            h = 0.5 * float(frame.drum_diameter)
            ax.add_patch(Circle((0, 0), h, fill=False, lw=1, color="k"))
            ax.set_xlim(-h, h)
            ax.set_ylim(-h, h)
        ax.set_title(f"{label}, t = {frame.time:.2f} s", fontsize=9)
    return fig


def figure2(stats_list: Sequence[RunStatistics]) -> Any:
    """Fig. 2: top row chain-length frequency, bottom row mean max. pressure vs L; one column per
    run, shared axes within each row."""
    n = len(stats_list)
    fig = _figure((3.6 * n, 6.0))
    axes = fig.subplots(2, n, squeeze=False, sharex=True, sharey="row")
    for c, st in enumerate(stats_list):
        frequency_plot(st, axes[0, c])
        max_pressure_plot(st, axes[1, c])
        axes[0, c].set_title(regime_label(st))
    for ax in axes[0]:
        ax.xaxis.set_tick_params(labelbottom=True)
    return fig


def figure3(stats_list: Sequence[RunStatistics]) -> Any:
    """Fig. 3: mean number of grains per chain with P_i > P vs L; one panel per run, shared axes."""
    n = len(stats_list)
    fig = _figure((3.6 * n, 3.4))
    axes = fig.subplots(1, n, squeeze=False, sharex=True, sharey=True)[0]
    for c, st in enumerate(stats_list):
        above_plot(st, axes[c])
        axes[c].set_title(regime_label(st))
    return fig


def map_scales(stats_list: Sequence[RunStatistics]) -> tuple[float, float]:
    """Shared colour-scale tops over all runs: (mean P in dyn, P > high per frame per cm²)."""
    pressure, density = [], []
    for st in stats_list:
        m = st.maps
        for kind in ("chain", "nonchain"):
            mp = np.array(getattr(m, f"mean_pressure_{kind}"))
            mp[getattr(m, f"samples_{kind}") < MIN_SAMPLES] = np.nan
            pressure.append(mp)
            density.append(np.where(m.visited, getattr(m, f"high_density_{kind}"), np.nan))
    return _shared_max(pressure), _shared_max(density)


def figure_maps(stats: RunStatistics, pmax: float, dmax: float) -> Any:
    """Figs. 4–6 for one run: left mean P_i, right grains with P_i > high per frame per cm²; top
    non-chain grains, bottom chain grains; colour scales topped at ``pmax`` and ``dmax``."""
    fig = _figure((9.0, 8.0))
    axes = fig.subplots(2, 2)
    hi = f"{stats.high:g}"
    for r, (kind, who) in enumerate((("nonchain", "not in a chain"), ("chain", "in a chain"))):
        map_plot(stats, f"mean_pressure_{kind}", axes[r, 0], vmax=pmax,
                 label="mean pressure $P_i$ (dyn)")
        axes[r, 0].set_title(f"mean $P_i$, grains {who}", fontsize=9)
        map_plot(stats, f"high_density_{kind}", axes[r, 1], vmax=dmax,
                 label=f"grains with $P_i$ > {hi} dyn per frame per cm²")
        axes[r, 1].set_title(f"grains with $P_i$ > {hi} dyn, {who}", fontsize=9)
    fig.suptitle(f"{regime_label(stats)}: time-averaged over {stats.n_frames} frames "
                 f"({stats.time[0]:.2f}–{stats.time[-1]:.2f} s)")
    return fig


def figure_ratio(stats_list: Sequence[RunStatistics]) -> Any:
    """P_i / P_i^(av) histograms of all runs in one panel."""
    fig = _figure((5.0, 3.6))
    ax = fig.add_subplot()
    for q, st in enumerate(stats_list):
        ratio_plot(st, ax, color=f"C{q}", label=regime_label(st))
    ax.legend(fontsize=8)
    return fig


def _save(fig: Any, out: Path, stem: str, overwrite: bool, formats: Sequence[str]) -> list[Path]:
    paths = [out / f"{stem}.{ext}" for ext in formats]
    for p in paths:
        if p.exists() and not overwrite:
            raise OutputError(f"{p}: already exists; pass --overwrite to replace it")
    for p in paths:
        try:
            fig.savefig(p, dpi=150)
        except OSError as exc:
            raise OutputError(f"{p}: cannot write ({exc.strerror}); check --out") from None
    return paths


def prepare_figure_dir(out: Path, names: Sequence[str], overwrite: bool) -> None:
    """Refuse to replace any of ``names`` in ``out`` unless ``overwrite``; create ``out``."""
    if not overwrite:
        for name in names:
            if (out / name).exists():
                raise OutputError(f"{out / name}: already exists; pass --overwrite to replace it")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{out}: cannot create the figure directory ({exc.strerror})") from None


def per_run_outputs(stem: str, has_result: Sequence[bool],
                    formats: Sequence[str] = FORMATS) -> list[str]:
    """File names ``<stem>_<k>.<ext>`` of the runs k (1-based) with ``has_result[k - 1]``."""
    return [f"{stem}_{k + 1}.{ext}" for k, w in enumerate(has_result) if w for ext in formats]


def draw_per_run(stem: str, draw: Any, results: Sequence[Any], labels: Sequence[str],
                 out: str | os.PathLike, overwrite: bool = False,
                 formats: Sequence[str] = FORMATS) -> list[Path]:
    """Write ``<stem>_<k>``, ``draw(result, label)``'s figure, for every run k (1-based) whose
    result is not None into ``out``; refuses to replace files unless ``overwrite``."""
    out = Path(out)
    names = per_run_outputs(stem, [r is not None for r in results], formats)
    if not names:
        return []
    prepare_figure_dir(out, names, overwrite)
    written: list[Path] = []
    for k, (r, label) in enumerate(zip(results, labels, strict=True)):
        if r is not None:
            written += _save(draw(r, label), out, f"{stem}_{k + 1}", True, formats)
    return written


def planned_outputs(n_runs: int, snapshots: bool, formats: Sequence[str] = FORMATS) -> list[str]:
    """File names :func:`draw_figures` writes for ``n_runs`` runs."""
    stems = (["fig1"] if snapshots else []) + ["fig2", "fig3"]
    stems += [f"fig{4 + k}" for k in range(n_runs)] + ["pressure_ratio"]
    return [f"{s}.{ext}" for s in stems for ext in formats]


def draw_figures(
    stats_list: Sequence[RunStatistics],
    out: str | os.PathLike,
    frames: Sequence[Frame] | None = None,
    overwrite: bool = False,
    formats: Sequence[str] = FORMATS,
) -> list[Path]:
    """Write every figure of ``stats_list`` into ``out`` (created if missing): fig1 (when
    ``frames`` holds one snapshot frame per run), fig2, fig3, fig4.. (one map figure per run) and
    pressure_ratio, each as PNG and PDF. Refuses to replace files unless ``overwrite``."""
    out = Path(out)
    if not stats_list:
        raise ValueError("draw_figures needs at least one RunStatistics")
    prepare_figure_dir(out, planned_outputs(len(stats_list), frames is not None, formats),
                       overwrite)
    written: list[Path] = []
    labels = [regime_label(st) for st in stats_list]
    first = stats_list[0]
    if frames is not None:
        written += _save(figure1(frames, labels, first.rule, first.pressure_walls), out, "fig1",
                         True, formats)
    written += _save(figure2(stats_list), out, "fig2", True, formats)
    written += _save(figure3(stats_list), out, "fig3", True, formats)
    pmax, dmax = map_scales(stats_list)
    for k, st in enumerate(stats_list):
        written += _save(figure_maps(st, pmax, dmax), out, f"fig{4 + k}", True, formats)
    written += _save(figure_ratio(stats_list), out, "pressure_ratio", True, formats)
    return written
