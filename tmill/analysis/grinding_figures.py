"""The grinding figure of a run whose grains break, from :class:`~tmill.analysis.grinding.Grinding`
(matplotlib).

``grinding_<k>`` (one per run with a grinding result, k its place among the runs given), four
panels (docs: tmill/analysis/grinding.py):

- the grinding curve: cumulative mass fraction passing each radius-class edge (fines included)
  at up to five times, log radius axis, the dotted line at min_radius;
- the mass median radius r50 against time and, on a second axis, the top class's mass fraction
  with the first-order lines m_1(t0) exp(−S_1 (t − t0)) of the event-based S_1 (dashed) and the
  disappearance fit (dotted) of the surviving original mass (Austin, Klimpel & Luckie 1984);
- S_i against the class's geometric-middle radius, log-log: the event-based rates with their
  counting errors (filled) and the fits with theirs (open);
- the cumulative breakage function B_ij against x_i/x_j, the upper edge of class i over that of
  the parent class j, one curve per parent class with events, log x, linear B (the last point
  of each: the fraction below min_radius, the fines).

pyplot-free :class:`matplotlib.figure.Figure` objects, as in :mod:`tmill.analysis.figures`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tmill.analysis.figures import FORMATS, _figure, draw_per_run, per_run_outputs

if TYPE_CHECKING:  # pragma: no cover
    from tmill.analysis.grinding import Grinding

__all__ = ["draw_grinding_figures", "grinding_figure", "planned_grinding_outputs"]

#: Times drawn on the grinding curve (evenly spread over the frames).
CURVES = 5


def _curve_panel(ax: Any, g: Grinding) -> None:
    d, edges = g.distribution, g.classes.edges
    f = len(d.time)
    for q, k in enumerate(sorted({round(m * (f - 1) / (CURVES - 1)) for m in range(CURVES)})):
        ax.plot(edges, d.passing[k], "o-", ms=3, lw=1.1, color=f"C{q}",
                label=f"t = {d.time[k]:.3g} s")
    ax.axvline(g.classes.min_radius, color="0.4", ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("radius r (cm; dotted: min_radius)")
    ax.set_ylabel("cumulative mass fraction passing r")
    ax.set_title("grinding curve (fines included)", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")


def _time_panel(ax: Any, g: Grinding) -> None:
    d, r = g.distribution, g.rates
    t = d.time
    ax.plot(t, d.median, "-", color="C0", lw=1.2, label="median radius r50")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("mass median radius r50 (cm)", color="C0")
    twin = ax.twinx()
    twin.plot(t, d.top_fraction, "-", color="C3", lw=1.2, label="top-class mass fraction")
    m0 = r.original_mass[0, 0] / d.total[0]
    tau = t - t[0]
    for s, style, what in ((r.rate[0], "--", "events"), (r.fit_rate[0], ":", "fit")):
        if np.isfinite(s):
            twin.plot(t, m0 * np.exp(-s * tau), style, color="0.3", lw=1,
                      label=f"exp(−S₁ (t − t₀)), S₁ = {s:.3g} 1/s ({what})")
    twin.set_ylabel("top-class mass fraction", color="C3")
    twin.set_ylim(bottom=0)
    handles = ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
    ax.legend(handles=handles, fontsize=7, loc="upper right")
    ax.set_title("median size and top-class disappearance", fontsize=9)


def _rate_panel(ax: Any, g: Grinding) -> None:
    x, r = g.classes.centre, g.rates
    seen = np.isfinite(r.rate) & (r.rate > 0)
    ax.errorbar(x[seen], r.rate[seen], yerr=np.nan_to_num(r.rate_err[seen]), fmt="o", ms=4,
                capsize=2, color="C0", label="events: broken mass / ∫m dt")
    fit = np.isfinite(r.fit_rate) & (r.fit_rate > 0)
    ax.errorbar(x[fit] * 1.03, r.fit_rate[fit], yerr=np.nan_to_num(r.fit_rate_err[fit]),
                fmt="o", ms=4, mfc="none", capsize=2, color="C1",
                label="fit: ln m° against t")
    ax.set_xscale("log")
    ax.set_xlim(g.classes.min_radius, g.classes.edges[0])  # the classes' span, even for one
    if seen.any() or fit.any():  # nothing positive cannot go on a log axis
        ax.set_yscale("log")
    ax.set_xlabel("class radius (cm, geometric middle)")
    ax.set_ylabel("specific breakage rate S_i (1/s)")
    ax.set_title("specific breakage rates", fontsize=9)
    ax.legend(fontsize=7)


def _breakage_panel(ax: Any, g: Grinding) -> None:
    b, edges = g.breakage, g.classes.edges
    for j in np.flatnonzero(b.events > 0):
        # At the edges x_j … x_n (1 at the parent's own top), against x_i/x_j: the curves of a
        # normalisable B (Austin et al. 1984) coincide.
        ax.plot(edges[j:] / edges[j], b.cumulative[j:, j], "o-", ms=3, lw=1.1,
                color=f"C{j % 10}",
                label=f"parents {edges[j + 1]:.3g}–{edges[j]:.3g} cm ({b.events[j]})")
    ax.set_xscale("log")
    # A linear B axis: with a few √2 classes B drops to 0 within a class or two, which a log
    # axis would not show.
    ax.set_ylim(-0.02, 1.05)
    if b.events.any():
        ax.legend(fontsize=7, loc="upper left")
    ax.set_xlabel("x_i / x_j: upper edge of product class i over the parent class's")
    ax.set_ylabel("cumulative breakage function B_ij")
    ax.set_title("breakage function (events per parent class)", fontsize=9)


def grinding_figure(g: Grinding, label: str) -> Any:
    """The grinding figure of one run (module docstring)."""
    fig = _figure((10.0, 7.5))
    axes = fig.subplots(2, 2)
    _curve_panel(axes[0, 0], g)
    _time_panel(axes[0, 1], g)
    _rate_panel(axes[1, 0], g)
    _breakage_panel(axes[1, 1], g)
    e = g.events
    fig.suptitle(f"{label}: grinding over {g.duration_s:.3g} s, {e.total} breakage events "
                 f"({e.per_revolution:.3g} per revolution)", fontsize=10)
    return fig


def planned_grinding_outputs(has_grinding: Sequence[bool],
                             formats: Sequence[str] = FORMATS) -> list[str]:
    """File names :func:`draw_grinding_figures` writes; ``has_grinding[k]``: whether run k has
    a grinding result."""
    return per_run_outputs("grinding", has_grinding, formats)


def draw_grinding_figures(results: Sequence[Grinding | None], labels: Sequence[str],
                          out: str | os.PathLike, overwrite: bool = False,
                          formats: Sequence[str] = FORMATS) -> list[Path]:
    """Write ``grinding_<k>`` for every run k (1-based) whose result is not None into ``out``.
    Refuses to replace files unless ``overwrite``."""
    return draw_per_run("grinding", grinding_figure, results, labels, out, overwrite, formats)
