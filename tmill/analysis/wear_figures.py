"""The liner-wear figure of a run, from :class:`~tmill.analysis.wear.WearResult` (matplotlib).

``liner_wear_<k>`` (one per run that has a wear result, k its place among the runs given): left,
the shell sectors against the drum-frame angle (deg, counter-clockwise from the drum frame's +x)
— sliding work per sector on top, impact energy per sector below with the impacts above the
threshold on a second axis — the bars' angular spans shaded; right, the same quantities of the
bars summed per edge kind (base, leading face, top, trailing face, or the edges' numbers). A
quantity the run did not record is a panel that says so.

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
    from tmill.analysis.wear import WearResult

__all__ = ["draw_wear_figures", "planned_wear_outputs", "wear_figure"]


def _legend(ax: Any, twin: Any) -> None:
    """One legend for a panel and its second axis."""
    handles = ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
    ax.legend(handles=handles, fontsize=7, loc="upper right")


def _missing(ax: Any, what: str) -> None:
    ax.text(0.5, 0.5, f"{what}\nnot recorded", ha="center", va="center", fontsize=9,
            transform=ax.transAxes, color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])


def _bar_spans(ax: Any, r: WearResult) -> None:
    """Shade each bar's angular span (drum frame) on a shell panel."""
    lay = r.layout
    for k in range(lay.bars):
        c = (lay.bar_centre + 360.0 * k / lay.bars) % 360.0
        for lo in (c - lay.bar_half_width, c - lay.bar_half_width - 360.0,
                   c - lay.bar_half_width + 360.0):
            ax.axvspan(lo, lo + 2.0 * lay.bar_half_width, color="0.85", lw=0, zorder=0)
    ax.set_xlim(0.0, 360.0)
    ax.set_xticks(np.arange(0, 361, 60))


def _shell_panels(axes: Sequence[Any], r: WearResult) -> None:
    lay = r.layout
    edges = np.arange(lay.sectors + 1) * lay.sector_width
    top, bottom = axes
    if r.sliding is None:
        _missing(top, "sliding work")
    else:
        _bar_spans(top, r)
        top.stairs(lay.shell(r.sliding), edges, color="C0", lw=1.2)
        top.set_ylabel("sliding work per sector (erg)")
    if r.impact_energy is None:
        _missing(bottom, "impacts (collisions)")
    else:
        _bar_spans(bottom, r)
        bottom.stairs(lay.shell(r.impact_energy), edges, color="C3", lw=1.2,
                      label="impact energy")
        bottom.set_ylabel("impact energy per sector (erg)")
        twin = bottom.twinx()
        twin.stairs(lay.shell(r.hard_impacts), edges, color="0.3", lw=0.8, ls="--",
                    label=f"impacts > {r.threshold:.3g} erg")
        twin.set_ylabel(f"impacts > {r.threshold:.3g} erg", fontsize=8)
        twin.set_ylim(bottom=0)
        _legend(bottom, twin)
    bottom.set_xlabel("drum-frame angle (deg, counter-clockwise)")
    top.set_title("shell sectors (grey: lifter bars)", fontsize=9)


def _bar_panels(axes: Sequence[Any], r: WearResult) -> None:
    lay = r.layout
    top, bottom = axes
    x = np.arange(lay.edges)
    if r.sliding is None:
        _missing(top, "sliding work")
    else:
        top.bar(x, lay.by_edge(r.sliding), color="C0")
        top.set_ylabel("sliding work, all bars (erg)")
        top.set_xticks(x, lay.edge_names, fontsize=8)
    if r.impact_energy is None:
        _missing(bottom, "impacts (collisions)")
    else:
        bottom.bar(x - 0.2, lay.by_edge(r.impact_energy), width=0.4, color="C3",
                   label="impact energy")
        bottom.set_ylabel("impact energy, all bars (erg)")
        twin = bottom.twinx()
        twin.bar(x + 0.2, lay.by_edge(r.hard_impacts), width=0.4, color="0.5",
                 label=f"impacts > {r.threshold:.3g} erg")
        twin.set_ylabel(f"impacts > {r.threshold:.3g} erg", fontsize=8)
        bottom.set_xticks(x, lay.edge_names, fontsize=8)
        _legend(bottom, twin)
    top.set_title(f"{lay.bars} lifter bars, per edge", fontsize=9)


def wear_figure(r: WearResult, label: str) -> Any:
    """The liner-wear figure of one run (module docstring)."""
    bars = r.layout.bars > 0
    fig = _figure((10.0 if bars else 5.5, 6.0))
    axes = fig.subplots(2, 2 if bars else 1, squeeze=False,
                        width_ratios=[2.0, 1.0] if bars else None)
    _shell_panels(axes[:, 0], r)
    if bars:
        _bar_panels(axes[:, 1], r)
    fig.suptitle(f"{label}: liner wear and impacts over {r.window.duration_s:.3g} s", fontsize=10)
    return fig


def planned_wear_outputs(has_wear: Sequence[bool], formats: Sequence[str] = FORMATS) -> list[str]:
    """File names :func:`draw_wear_figures` writes, ``has_wear[k]``: whether run k has a wear
    result."""
    return per_run_outputs("liner_wear", has_wear, formats)


def draw_wear_figures(results: Sequence[WearResult | None], labels: Sequence[str],
                      out: str | os.PathLike, overwrite: bool = False,
                      formats: Sequence[str] = FORMATS) -> list[Path]:
    """Write ``liner_wear_<k>`` for every run k (1-based) whose result is not None into ``out``.
    Refuses to replace files unless ``overwrite``."""
    return draw_per_run("liner_wear", wear_figure, results, labels, out, overwrite, formats)
