"""The summary of a run's statistics as text, JSON and CSV tables.

:meth:`tmill.analysis.statistics.RunStatistics.summary` builds the dict; this module turns it
into strict JSON (:func:`write_json`, NaN → null), a readable text (:func:`format_summary`) and
writes column tables as CSV (:func:`write_tables`). Units are those of the summary: cm, s, g,
dyn, erg, erg/s, angles in degrees.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tmill.analysis.comminution_summary import format_comminution
from tmill.analysis.grinding import format_grinding
from tmill.analysis.wear import format_wear
from tmill.errors import OutputError

#: The CSV tables of ``tmill analyze --csv`` (RunStatistics.write_csv), in writing order.
CSV_NAMES = ("per_frame.csv", "chain_lengths.csv", "chains.csv", "pressure_ratio.csv",
             "maps.csv")

__all__ = ["CSV_NAMES", "format_summary", "json_ready", "refuse_existing", "write_json",
           "write_tables"]


def json_ready(value: Any) -> Any:
    """Plain Python for ``json.dump``: numpy scalars → float/int, NaN/inf → None."""
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    return value


def write_json(path: str | os.PathLike, summary: dict[str, Any], overwrite: bool = False) -> Path:
    """Write ``summary`` as strict JSON (NaN already mapped to null) to ``path``."""
    p = Path(path)
    if p.exists() and not overwrite:
        raise OutputError(f"{p}: already exists; pass --overwrite to replace it")
    try:
        p.write_text(json.dumps(json_ready(summary), indent=2, allow_nan=False) + "\n")
    except OSError as exc:
        raise OutputError(f"{p}: cannot write ({exc.strerror}); check the directory") from None
    return p


def refuse_existing(paths: Sequence[Path]) -> None:
    """Raise a one-line OutputError for the first of ``paths`` that exists."""
    for p in paths:
        if p.exists():
            raise OutputError(f"{p}: already exists; pass --overwrite to replace it")


def write_tables(directory: str | os.PathLike, tables: Mapping[str, Mapping[str, np.ndarray]],
                 overwrite: bool = False) -> list[Path]:
    """Write each ``{file name: {column: (K,) array}}`` table as CSV into ``directory``
    (created if missing; NaN → empty cell). Refuses existing files unless ``overwrite``."""
    d = Path(directory)
    paths = [d / name for name in tables]
    if not overwrite:
        refuse_existing(paths)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{d}: cannot create the CSV directory ({exc.strerror})") from None
    for p, table in zip(paths, tables.values(), strict=True):
        _write_table(p, table)
    return paths


def _write_table(path: Path, columns: Mapping[str, np.ndarray]) -> None:
    names = list(columns)
    cols = [np.asarray(columns[k]) for k in names]
    try:
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(names)
            for row in zip(*cols, strict=True):
                w.writerow([_cell(v) for v in row])
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror}); check the directory") from None


def _cell(v: Any) -> str:
    if isinstance(v, str):  # numpy's str_ is a str: species names
        return str(v)
    if isinstance(v, (np.integer, int)):
        return str(int(v))
    f = float(v)
    return "" if math.isnan(f) else repr(f)


def _fmt(v: Any, spec: str = ".4g", unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:{spec}}" + (f" {unit}" if unit else "")


def _pct(v: float | None) -> float | None:
    return None if v is None else 100.0 * v


def _charge_lines(c: dict[str, Any] | None) -> list[str]:
    """The charge shape's lines (docs/analysis.md, "Charge shape"); none without a drum."""
    if not c:
        return []

    def pm(key: str, spec: str = ".1f") -> str:
        return f"{_fmt(c[key + '_deg'], spec)}° ± {_fmt(c[key + '_std'], '.1f')}°"

    return [
        f"  charge shape      toe {pm('toe_angle')}, shoulder {pm('shoulder_angle')} (from the "
        f"bottom, + on the rising side); repose {pm('repose_angle')}",
        f"  bed               expansion {_fmt(c['bed_expansion'], '.3f')} ± "
        f"{_fmt(c['bed_expansion_std'], '.2g')} (solid fraction "
        f"{_fmt(c['bed_solid_fraction'], '.3f')} of {_fmt(c['bed_area'], '.3g', 'cm²')}; at rest "
        f"{c['settings']['rest_packing']:g}); airborne {_fmt(_pct(c['airborne_fraction']), '.1f')}"
        f" %, in flight {_fmt(_pct(c['flight_fraction']), '.1f')} %",
        f"  impacts           {c['impacts'] if c['impacts'] is not None else 'n/a'} flights, land "
        f"at {pm('impact_angle')}; {_fmt(_pct(c['impact_on_shell_fraction']), '.1f')} % on the "
        f"bare shell, {_fmt(_pct(c['impact_on_bed_fraction']), '.1f')} % on the charge",
    ]


def format_summary(s: dict[str, Any]) -> str:
    """A readable multi-line text of a :meth:`RunStatistics.summary` dict."""
    d = s["chain_length_decay"]
    t = s["max_pressure_vs_length"]
    r = s["pressure_ratio"]
    sm = s["stress_maximum"]
    tb = s["torque_balance"]
    rule = s["chain_rule"]
    frac = ", ".join(
        f"> {k} dyn: {_fmt(v, '.3f')}" for k, v in s["pressure_fraction_above"].items()
    )
    rel = tb["relative_difference"]
    rel = 100.0 * rel if rel is not None else None
    in_chains = s["chain_grain_fraction"]  # None where no frame holds a grain
    in_chains = 100.0 * in_chains if in_chains is not None else None
    lines = [
        f"{s['file']}  ({s['scene_name'] or 'unnamed scene'})",
        f"  frames            {s['frames']} of {s['frames_in_file']}"
        f"{' (truncated run)' if s['truncated'] else ''}, t = {_fmt(s['time_start'], '.3f')}"
        f" .. {_fmt(s['time_end'], '.3f')} s; {s['grains']} grains, drum Ω = "
        f"{_fmt(s['drum_omega'], '.3g', 'rad/s')}",
        f"  chain rule        P > {rule['threshold']:g} dyn, {rule['criterion']}, alignment "
        f"{rule['alignment']:g}, {rule.get('linking', 'mutual')} links; P_i "
        f"{'with' if s.get('pressure_walls', True) else 'without'} the walls",
        f"  pressure          mean {_fmt(s['pressure_mean'], '.4g', 'dyn')}; fraction {frac}",
        f"  chains            {_fmt(s['chains_per_frame'], '.2f')} per frame, "
        f"{_fmt(in_chains, '.1f')} % of grains, mean length "
        f"{_fmt(s['chain_length_mean'], '.2f')}, longest {s['chain_length_max']}",
        f"  length decay      L0 = {_fmt(d['L0'], '.3g')} ± {_fmt(d['L0_err'], '.2g')} "
        f"(jackknife ± {_fmt(d['L0_err_jackknife'], '.2g')}) grains over L = {d['L_min']}.."
        f"{d['L_max']}, R² = {_fmt(d['r2'], '.3f')}",
        f"  max P vs L        slope {_fmt(t['slope'], '.3g')} ± {_fmt(t['slope_err'], '.2g')} "
        f"dyn/grain, Spearman {_fmt(t['spearman'], '.2f')}, ratio L_max/L=2 "
        f"{_fmt(t['growth_ratio'], '.2f')} (L = {t['L_min']}..{t['L_max']})",
        f"  P_i/P_av (chains) median {_fmt(r['median'], '.3g')}, 99th pct {_fmt(r['p99'], '.3g')},"
        f" max {_fmt(r['max'], '.3g')} (n = {r['n']})",
        f"  stress maximum    {_fmt(sm['angle_deg'], '.0f')}° from the bottom, "
        f"{_fmt(sm['distance_from_wall'], '.2f', 'cm')} from the wall (map of P > "
        f"{sm['threshold']:g} dyn); events: mean angle {_fmt(sm['events_mean_angle_deg'], '.0f')}"
        f"°, median wall distance {_fmt(sm['events_median_wall_distance'], '.2f', 'cm')}",
        f"  centre of mass    ({_fmt(s['com_x_mean'], '.3f')}, {_fmt(s['com_y_mean'], '.3f')}) cm,"
        f" angle {_fmt(s['com_angle_deg'], '.1f')}°",
        f"  kinetic energy    {_fmt(s['kinetic_energy_mean'], '.4g', 'erg')} (mean; from "
        f"{s['kinetic_energy_source']})",
        f"  wall torque       {_fmt(tb['wall_torque_mean'], '.4g')} ± "
        f"{_fmt(tb['wall_torque_sem'], '.2g', 'dyn cm')}; M g <x_cm> = "
        f"{_fmt(tb['gravity_torque_mean'], '.4g', 'dyn cm')} (difference "
        f"{_fmt(rel, '+.1f')} %)",
        f"  power draw        Ω<τ> = {_fmt(s['power_draw'], '.4g', 'erg/s')} "
        f"({_fmt(s['power_draw_W'], '.3g', 'W')}); from wall work "
        f"{_fmt(s['power_from_wall_work'], '.4g', 'erg/s')}",
    ]
    for name, sp in (s.get("species") or {}).items():
        above = ", ".join(f"> {k}: {_fmt(v, '.3f')}" for k, v in sp["fraction_above"].items())
        lines.append(
            f"  species {name:<9} {sp['grains']} grains, mean P {_fmt(sp['pressure_mean'], '.4g')}"
            f" dyn, fraction {above}; {_fmt(_pct(sp['chain_fraction']), '.1f')} % in chains, "
            f"in {_fmt(_pct(sp['chains_with']), '.1f')} % of the chains")
    lines += _charge_lines(s.get("charge"))
    lines += format_comminution(s)
    lines += format_wear(s.get("wear"))
    lines += format_grinding(s.get("grinding"))
    lines += [f"  note              {n}" for n in s.get("notes", [])]
    return "\n".join(lines)
