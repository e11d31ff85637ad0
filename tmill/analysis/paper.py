"""``tmill paper``: run the paper's three regimes, analyse them, draw every figure, render the
snapshots and write ``report.md`` — each claim of Buchholtz & Pöschel (1997) next to what this run
measured, marked holds / does not hold by a criterion stated in the report (docs/analysis.md).

The claims are judged from :meth:`RunStatistics.summary` dicts only (:func:`evaluate_claims`), so a
report can be re-derived from the summary JSON files it writes. Running the scenes needs the engine
(Taichi); everything else here is numpy, h5py and matplotlib.
"""

from __future__ import annotations

import math
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tmill.errors import OutputError, TmillError

#: The paper's regimes, slowest first.
PAPER_SCENES = ("mill-omega02.toml", "mill-omega10.toml", "mill-omega19.toml")
#: ``--quick``: short phases so that the whole command is a smoke test of a minute or less. The
#: numbers it reports are not the paper's steady state (the bed has barely settled).
QUICK_OVERRIDES: dict[str, Any] = {
    "run.settle_time": 0.15, "run.spinup_time": 0.1, "run.measure_time": 0.1,
    "run.frame_interval": 0.01,
}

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
    and ``borderline`` (empty, or which deciding numbers sit near their thresholds)."""

    claim: str
    verdict: str
    evidence: str
    criterion: str
    borderline: str = ""


def _near(value: Any, threshold: float, tol: float | None = None) -> bool:
    """True if ``value`` lies within ``tol`` (absolute; default BORDERLINE × |threshold|) of
    ``threshold``."""
    if value is None or not math.isfinite(value):
        return False
    return abs(value - threshold) <= (BORDERLINE * abs(threshold) if tol is None else tol)


def _num(v: Any, spec: str = ".3g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:{spec}}"


def _label(s: dict[str, Any]) -> str:
    return f"Ω = {_num(s.get('drum_omega'), 'g')} rad/s"


def _exponential(s: dict[str, Any], flags: list[str]) -> tuple[bool | None, str]:
    d = s["chain_length_decay"]
    if not d.get("points"):
        return None, f"{_label(s)}: no length with ≥ {d.get('min_count', 3)} chains"
    ok = bool(d["decays"] and d["points"] >= EXP_MIN_POINTS and (d["r2"] or 0) >= EXP_MIN_R2)
    if d["decays"] and _near(d["r2"], EXP_MIN_R2, 0.02):
        flags.append(f"{_label(s)}: R² = {_num(d['r2'], '.3f')} vs {EXP_MIN_R2}")
    return ok, (f"{_label(s)}: L₀ = {_num(d['L0'])} ± {_num(d['L0_err'], '.2g')}, R² = "
                f"{_num(d['r2'], '.3f')} over L = {d['L_min']}..{d['L_max']} "
                f"({d['points']} lengths)")


def _growth(s: dict[str, Any], flags: list[str]) -> tuple[bool | None, str]:
    t = s["max_pressure_vs_length"]
    text = (f"{_label(s)}: slope {_num(t['slope'])} ± {_num(t['slope_err'], '.2g')} dyn/grain, "
            f"Spearman ρ = {_num(t['spearman'], '.2f')}, max P at L = {t['L_max']} / at L = 2: "
            f"{_num(t['growth_ratio'], '.2f')} ({t['points']} lengths with ≥ "
            f"{t['min_chains']} chains)")
    if (t.get("points") or 0) < GROWTH_MIN_POINTS or t["slope"] is None:
        return None, text
    err = t["slope_err"] or 0.0
    grows = bool((t["spearman"] or 0) >= GROWTH_MIN_RHO and t["slope"] > GROWTH_SIGMAS * err)
    if _near(t["spearman"], GROWTH_MIN_RHO, 0.05):
        flags.append(f"{_label(s)}: ρ = {_num(t['spearman'], '.2f')} vs {GROWTH_MIN_RHO}")
    if err > 0 and _near(t["slope"] / err, GROWTH_SIGMAS, 0.5):
        sig = t["slope"] / err
        flags.append(f"{_label(s)}: slope = {_num(sig, '.2f')} σ vs {GROWTH_SIGMAS:g} σ")
    return grows, text


def _bottom_wall(s: dict[str, Any], flags: list[str]) -> tuple[bool | None, str]:
    sm = s["stress_maximum"]
    d = s.get("drum_diameter")
    if sm.get("angle_deg") is None or not d:
        return None, f"{_label(s)}: no grain above {_num(sm.get('threshold'), 'g')} dyn"
    near = sm["distance_from_wall"] <= WALL_MAX_FRACTION * d
    ok = bool(abs(sm["angle_deg"]) <= BOTTOM_MAX_ANGLE and near)
    if _near(abs(sm["angle_deg"]), BOTTOM_MAX_ANGLE):
        ang = _num(sm["angle_deg"], ".0f")
        flags.append(f"{_label(s)}: angle {ang}° vs ±{BOTTOM_MAX_ANGLE:g}°")
    if _near(sm["distance_from_wall"], WALL_MAX_FRACTION * d):
        flags.append(f"{_label(s)}: wall distance {_num(sm['distance_from_wall'], '.2f')} cm vs "
              f"{WALL_MAX_FRACTION * d:.2g} cm")
    return ok, (f"{_label(s)}: peak {_num(sm['angle_deg'], '.0f')}° from the bottom, "
                f"{_num(sm['distance_from_wall'], '.2f')} cm from the wall (all P > "
                f"{_num(sm['threshold'], 'g')} dyn grains: mean angle "
                f"{_num(sm['events_mean_angle_deg'], '.0f')}°, median wall distance "
                f"{_num(sm['events_median_wall_distance'], '.2f')} cm)")


def _combine(parts: Sequence[bool | None]) -> str:
    if any(p is None for p in parts):
        return UNKNOWN
    return HOLDS if all(parts) else FAILS


def evaluate_claims(summaries: Sequence[dict[str, Any]]) -> list[Claim]:
    """Judge the paper's claims from the summaries of the three regimes (any order; sorted by Ω).

    With fewer than three runs only the per-regime claims that make sense are judged against the
    slowest runs; the comparison with Ω = 19 rad/s needs the fastest run to be distinct.
    """
    runs = sorted(summaries, key=lambda s: s.get("drum_omega") or 0.0)
    if not runs:
        return []
    slow, fast = runs[:-1] or runs, runs[-1]
    claims: list[Claim] = []

    flags: list[str] = []
    results = [_exponential(s, flags) for s in runs]
    claims.append(Claim(
        "The frequency of force chains decreases almost exponentially with their length L "
        "(fig. 2 left).",
        _combine([r[0] for r in results]), "; ".join(r[1] for r in results),
        f"in every regime: a decaying weighted fit of ln(frequency) vs L with R² ≥ {EXP_MIN_R2} "
        f"over ≥ {EXP_MIN_POINTS} lengths that have ≥ 3 chains", "; ".join(flags),
    ))

    flags = []
    results = [_growth(s, flags) for s in runs]
    if len(runs) >= 2:
        parts = [r[0] for r in results[:-1]] + [
            None if results[-1][0] is None else not results[-1][0]]
        claims.append(Claim(
            "The mean maximal pressure in a chain grows with its length at Ω = 2 and 10 rad/s, "
            "but shows no such dependence at 19 rad/s (fig. 2 right).",
            _combine(parts), "; ".join(r[1] for r in results),
            f"'grows': Spearman ρ ≥ {GROWTH_MIN_RHO} and slope > {GROWTH_SIGMAS:g} σ over ≥ "
            f"{GROWTH_MIN_POINTS} lengths with ≥ 5 chains; required for the slower regimes, "
            "required *not* to hold for the fastest", "; ".join(flags),
        ))

    flags = []
    results = [_bottom_wall(s, flags) for s in slow]
    # The fastest regime is listed, not judged: its margins do not matter.
    results += [_bottom_wall(s, []) for s in runs[len(slow):]]
    claims.append(Claim(
        "The maxima of the time-averaged distribution of grains with P_i > 3000 dyn lie at the "
        "bottom of the cylinder near the wall (figs. 4–5).",
        _combine([r[0] for r in results[: len(slow)]]), "; ".join(r[1] for r in results),
        f"for the slower regimes: the peak of the smoothed map of P_i > 3000 dyn grains per frame "
        f"within {BOTTOM_MAX_ANGLE:g}° of the bottom and within D/8 = "
        f"{_num(WALL_MAX_FRACTION * (fast.get('drum_diameter') or 0), '.2g')} cm of the wall "
        "(the fastest regime is listed, not judged)", "; ".join(flags),
    ))

    if len(runs) >= 2:
        frac = [s["pressure_fraction_above"].get("3000") for s in runs]
        known = all(f is not None for f in frac)
        ok = known and all(frac[-1] < f for f in frac[:-1])
        flags = []
        if known and _near(frac[-1], min(frac[:-1])):
            flags.append(f"fastest {_num(100 * frac[-1], '.2f')} % vs "
                         f"{_num(100 * min(frac[:-1]), '.2f')} %")
        claims.append(Claim(
            "Fewer grains feel high pressure at Ω = 19 rad/s than at 2 and 10 rad/s "
            "(fig. 6 vs figs. 4–5).",
            UNKNOWN if not known else (HOLDS if ok else FAILS),
            "; ".join(f"{_label(s)}: {_num(100 * f if f is not None else None, '.2f')} % of "
                      "grain-frames above 3000 dyn" for s, f in zip(runs, frac, strict=True)),
            "the fraction of grain-frames with P_i > 3000 dyn is smallest in the fastest regime",
            "; ".join(flags),
        ))

    ratios = [s["pressure_ratio"] for s in runs]
    lo, hi = RATIO_P99_RANGE
    parts = [None if r.get("p99") is None else lo <= r["p99"] <= hi for r in ratios]
    flags = []
    for sm, r in zip(runs, ratios, strict=True):
        if _near(r.get("p99"), lo) or _near(r.get("p99"), hi):
            flags.append(f"{_label(sm)}: 99th percentile {_num(r['p99'])} vs [{lo:g}, {hi:g}]")
    claims.append(Claim(
        "Grains in force chains feel pressures up to ~100 times the local average P_i^(av) of "
        "non-chain grains within 4 R̄.",
        _combine(parts),
        "; ".join(f"{_label(s)}: median {_num(r.get('median'))}, 99th percentile "
                  f"{_num(r.get('p99'))}, max {_num(r.get('max'))}"
                  for s, r in zip(runs, ratios, strict=True)),
        f"in every regime the 99th percentile of P_i/P_i^(av) over chain grain-frames lies in "
        f"[{lo:g}, {hi:g}] (within a factor 3 of 100)", "; ".join(flags),
    ))
    return claims


# ---------------------------------------------------------------------------------------------
# The report
# ---------------------------------------------------------------------------------------------


def _table(summaries: Sequence[dict[str, Any]]) -> list[str]:
    rows = [
        ("frames analysed", lambda s: f"{s['frames']}" + (" (truncated)" * bool(s["truncated"]))),
        ("time span (s)", lambda s: f"{_num(s['time_start'], '.2f')}–"
         f"{_num(s['time_end'], '.2f')}"),
        ("mean pressure (dyn)", lambda s: _num(s["pressure_mean"], ".4g")),
        ("grain-frames with P > 1000 dyn", lambda s: _pct(s["pressure_fraction_above"], "1000")),
        ("grain-frames with P > 3000 dyn", lambda s: _pct(s["pressure_fraction_above"], "3000")),
        ("chains per frame", lambda s: _num(s["chains_per_frame"], ".1f")),
        ("grains in chains", lambda s: f"{_num(100 * s['chain_grain_fraction'], '.1f')} %"),
        ("longest chain (grains)", lambda s: f"{s['chain_length_max']}"),
        ("decay length L₀ (grains)", lambda s: f"{_num(s['chain_length_decay']['L0'])} ± "
         f"{_num(s['chain_length_decay']['L0_err'], '.2g')}"),
        ("centre-of-mass angle (°)", lambda s: _num(s["com_angle_deg"], ".1f")),
        ("kinetic energy (erg)", lambda s: _num(s["kinetic_energy_mean"], ".4g")),
        ("⟨τ_wall⟩ (dyn cm)", lambda s: f"{_num(s['wall_torque_mean'], '.4g')} ± "
         f"{_num(s['torque_balance']['wall_torque_sem'], '.2g')}"),
        ("M g ⟨x_cm⟩ (dyn cm)", lambda s: _num(s["gravity_torque_mean"], ".4g")),
        ("torque balance difference", lambda s: _pct_signed(
            s["torque_balance"]["relative_difference"])),
        ("power draw Ω⟨τ⟩ (W)", lambda s: _num(s["power_draw_W"], ".3g")),
        ("power from wall work (W)", lambda s: _num(
            None if s["power_from_wall_work"] is None else 1e-7 * s["power_from_wall_work"],
            ".3g")),
    ]
    lines = ["| | " + " | ".join(_label(s) for s in summaries) + " |",
             "|---|" + "---|" * len(summaries)]
    for name, f in rows:
        lines.append(f"| {name} | " + " | ".join(f(s) for s in summaries) + " |")
    return lines


def _pct(d: dict[str, Any], key: str) -> str:
    v = d.get(key)
    return "n/a" if v is None else f"{100 * v:.2f} %"


def _pct_signed(v: float | None) -> str:
    return "n/a" if v is None else f"{100 * v:+.1f} %"


def write_report(
    path: Path,
    summaries: Sequence[dict[str, Any]],
    claims: Sequence[Claim],
    timings: dict[str, float],
    figures: Sequence[Path],
    snapshots: Sequence[Path],
    quick: bool,
    notes: Sequence[str] = (),
) -> Path:
    """Write ``report.md`` (paths relative to its directory)."""
    root = path.parent
    mode = "quick (smoke test: very short settle, spin-up and measurement)" if quick else "full"
    total = timings.get("total", float("nan"))
    lines = [
        "# tmill paper: Buchholtz & Pöschel (1997) reproduced",
        "",
        f"Mode: **{mode}**. Run time **{total:.0f} s** ({total / 60:.1f} min) on "
        f"{platform.node() or 'this machine'} ({os.cpu_count()} CPUs, {platform.machine()}, "
        f"Python {platform.python_version()}); generated {time.strftime('%Y-%m-%d %H:%M')}.",
        "",
    ]
    if quick:
        lines += ["> Quick mode checks that the pipeline works end to end. Its runs are far too "
                  "short for a steady state, so the verdicts below say nothing about the paper.",
                  ""]
    lines += ["## Claims", "", "| claim | verdict | measured | criterion |", "|---|---|---|---|"]
    for c in claims:
        verdict = f"**{c.verdict}**" + (" (borderline)" if c.borderline else "")
        evidence = c.evidence + (f". Borderline: {c.borderline}" if c.borderline else "")
        lines.append(f"| {c.claim} | {verdict} | {evidence} | {c.criterion} |")
    lines += ["", f"*Borderline*: a deciding number lies within {100 * BORDERLINE:.0f} % of its "
              "threshold (R² within 0.02, Spearman ρ within 0.05, a slope within 0.5 σ); the "
              "verdict could flip with another seed or a longer run."]
    lines += ["", "## Measurements", ""] + _table(summaries)
    lines += ["", "Chain rule: P_i > "
              f"{summaries[0]['chain_rule']['threshold']:g} dyn, criterion "
              f"{summaries[0]['chain_rule']['criterion']}, alignment "
              f"{summaries[0]['chain_rule']['alignment']:g} (docs/analysis.md)." if summaries
              else ""]
    lines += ["", "## Run time", "", "| stage | wall time (s) |", "|---|---|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in timings.items()]
    if figures:
        lines += ["", "## Figures", ""]
        for p in figures:
            if p.suffix == ".png":
                rel = os.path.relpath(p, root)
                pdf = p.with_suffix(".pdf")
                extra = f" ([pdf]({os.path.relpath(pdf, root)}))" if pdf in figures else ""
                lines.append(f"- [{p.stem}]({rel}){extra}")
        lines += ["", "fig1: snapshots (matplotlib); fig2: chain-length frequency and mean "
                  "maximal pressure vs L; fig3: grains per chain with P_i > P vs L; fig4–fig6: "
                  "time-averaged maps per regime (shared colour scales); pressure_ratio: "
                  "P_i/P_i^(av) of chain grains."]
    if snapshots:
        lines += ["", "## Snapshots (renderer)", ""]
        lines += [f"![{p.stem}]({os.path.relpath(p, root)})" for p in snapshots]
    if notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in notes]
    for s in summaries:
        for n in s.get("notes", []):
            lines.append(f"- {s['scene_name']}: {n}")
    try:
        path.write_text("\n".join(lines) + "\n")
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror}); check --out") from None
    return path


# ---------------------------------------------------------------------------------------------
# The whole pipeline
# ---------------------------------------------------------------------------------------------


def default_scenes_dir() -> Path:
    """``./scenes`` if it holds the paper scenes, else the repository's ``scenes`` folder."""
    here = Path("scenes")
    if all((here / s).exists() for s in PAPER_SCENES):
        return here
    return Path(__file__).resolve().parents[2] / "scenes"


def _say(msg: str) -> None:
    print(f"tmill paper: {msg}", file=sys.stderr, flush=True)


def render_snapshots(runs: Sequence[Path], out: Path, size: int = 800) -> list[Path]:
    """Render the last frame of each run with :mod:`tmill.render` into ``out``/<run>.png."""
    import numpy as np

    from tmill.io.runfile import RunFile

    try:
        from tmill.render import render_frames
    except ImportError as exc:
        raise TmillError(f"renderer not available ({exc}); snapshots skipped") from None
    from matplotlib.image import imsave

    from tmill.analysis.chains import ForceChains

    chains = ForceChains()  # the paper's rule: its defaults
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for run in runs:
        with RunFile(run) as rf:
            frame = rf.frame(-1)
            name = str(rf.meta.get("scene_name") or run.stem)
        images: list[np.ndarray] = []
        render_frames([frame], images.append, size=size, caption=name,
                      bonds_of=lambda f: chains.compute_frame(f).bonds)
        p = out / f"{run.stem}.png"
        imsave(p, np.asarray(images[0]))
        paths.append(p)
    return paths


def run_paper(
    out: str | os.PathLike = "out/paper",
    quick: bool = False,
    overwrite: bool = False,
    reuse: bool = False,
    threads: int | None = None,
    render: bool = True,
    scenes_dir: str | os.PathLike | None = None,
    progress: bool | None = None,
    overrides: dict[str, Any] | None = None,
    say: Callable[[str], None] = _say,
) -> Path:
    """Run, analyse, draw, render and report; returns the path of ``report.md``.

    Run files go to ``out``/runs (``reuse``: analyse existing complete ones instead of running
    again), summaries to ``out``/summaries, figures to ``out``/figures, renderer snapshots to
    ``out``/snapshots. Existing outputs are refused unless ``overwrite``.
    """
    from tmill.analysis.figures import draw_figures
    from tmill.analysis.statistics import RunStatistics, open_run, write_json

    t_start = time.perf_counter()
    out = Path(out)
    scenes_dir = Path(scenes_dir) if scenes_dir else default_scenes_dir()
    scenes = [scenes_dir / s for s in PAPER_SCENES]
    missing = [str(s) for s in scenes if not s.exists()]
    if missing:
        raise TmillError(f"paper scenes not found: {', '.join(missing)}; run from the repository "
                         "root or pass --scenes DIR")
    report = out / "report.md"
    if report.exists() and not overwrite:
        raise OutputError(f"{report}: already exists; pass --overwrite to replace it")
    runs_dir = out / "runs"
    try:
        for d in (out, runs_dir, out / "summaries"):
            d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{out}: cannot create the output directory ({exc.strerror})") from None
    over = dict(QUICK_OVERRIDES if quick else {})
    over.update(overrides or {})
    timings: dict[str, float] = {}
    notes: list[str] = []
    run_paths: list[Path] = []
    for k, scene_path in enumerate(scenes):
        run_path = runs_dir / f"{scene_path.stem}.h5"
        run_paths.append(run_path)
        if reuse and run_path.exists():
            with open_run(run_path) as rf:
                complete = not rf.truncated
            if complete:
                say(f"reusing {run_path}")
                notes.append(f"{run_path.name}: reused an existing run file (--reuse)")
                continue
        if run_path.exists() and not overwrite:
            raise OutputError(f"{run_path}: already exists; pass --overwrite to run again or "
                              "--reuse to analyse it")
        from tmill import runner
        from tmill.scene import load_scene

        scene = load_scene(scene_path, overrides=over)
        say(f"running {scene.name} ({k + 1}/3): {scene.n} grains, Ω = {scene.drum_omega:g} "
            f"rad/s, {scene.total_steps} steps")
        t0 = time.perf_counter()
        result = runner.execute(scene, run_path, overwrite=True, progress=progress,
                                threads=threads)
        timings[f"run {scene.name}"] = time.perf_counter() - t0
        got = Path(getattr(result, "path", result))
        if got != run_path:  # pragma: no cover - the runner writes where it is told
            run_paths[-1] = got

    t0 = time.perf_counter()
    stats_list, summaries, frames = [], [], []
    for run_path in run_paths:
        say(f"analysing {run_path}")
        with open_run(run_path) as rf:
            st = RunStatistics().compute(rf)
            frames.append(rf.frame(int(st.frame_index[-1])))
        stats_list.append(st)
        s = st.summary()
        summaries.append(s)
        write_json(out / "summaries" / f"{run_path.stem}.json", s, overwrite=True)
    timings["analysis"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    say(f"drawing figures into {out / 'figures'}")
    # Quick mode writes PNG only: PDFs double the drawing time of a smoke test.
    formats = ("png",) if quick else ("png", "pdf")
    figures = draw_figures(stats_list, out / "figures", frames=frames, overwrite=True,
                           formats=formats)
    timings["figures"] = time.perf_counter() - t0

    snapshots: list[Path] = []
    if render:
        t0 = time.perf_counter()
        try:
            say("rendering snapshots")
            snapshots = render_snapshots(run_paths, out / "snapshots")
        except (TmillError, RuntimeError, OSError) as exc:
            msg = " ".join(str(exc).split())
            notes.append(f"snapshots not rendered: {msg}")
            say(f"note: snapshots not rendered: {msg}")
        timings["snapshots"] = time.perf_counter() - t0
    else:
        notes.append("snapshots not rendered (--no-render)")

    claims = evaluate_claims(summaries)
    timings["total"] = time.perf_counter() - t_start
    write_report(report, summaries, claims, timings, figures, snapshots, quick, notes)
    say(f"wrote {report} in {timings['total']:.0f} s")
    return report
