"""Running the whole study: each part in turn, results.json rewritten after each, then the report.

Log lines go to ``log`` (stderr by default), stamped with the seconds since the start.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from tmill.bench.accuracy.cases import gas_drift, impact_errors, incline_errors, reference_for
from tmill.bench.accuracy.drum import Prepared, drum_run, drum_scene, prepare_drum, time_drum_all
from tmill.bench.accuracy.plan import (
    DEFAULT,
    DEFAULT_DT,
    SCHEMES,
    Plan,
    Scheme,
    clamp_key,
    dt_key,
    full_plan,
    quick_plan,
    smallest_pair_contact_time,
)
from tmill.bench.accuracy.report import fmt, write_report
from tmill.bench.accuracy.results import (
    DrumRun,
    GasDrift,
    ImpactErrors,
    InclineErrors,
    Meta,
    Reference,
    Results,
    RunCost,
    write_results,
)


def _git_commit() -> str:
    """Short HEAD of the checkout this package runs from, marked if tmill/ is modified."""
    try:
        root = Path(__file__).resolve().parents[3]
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "tmill"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return out.stdout.strip() + (" (tmill/ has uncommitted changes)" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _meta(command: str, quick: bool, tc: float) -> Meta:
    import taichi as ti

    return Meta(command=command, quick=quick, commit=_git_commit(),
                date=time.strftime("%Y-%m-%d %H:%M"),
                tmill_cpu=platform.processor() or platform.machine(), cores=os.cpu_count(),
                python=sys.version.split()[0], taichi=".".join(map(str, ti.__version__)), tc=tc)


@dataclass
class _Progress:
    """The results so far, rewritten to ``out``/results.json at every :meth:`save`."""

    out: Path
    results: Results
    log: Callable[[str], None]
    t_start: float

    def stamp(self, msg: str) -> None:
        self.log(f"[{time.perf_counter() - self.t_start:7.1f} s] {msg}")

    def save(self, **sections: object) -> None:
        meta = replace(self.results.meta, elapsed_s=time.perf_counter() - self.t_start)
        self.results = replace(self.results, meta=meta, **sections)
        write_results(self.out, self.results)


def _cost(p: _Progress, plan: Plan, prep: Prepared) -> None:
    cost = time_drum_all(plan, prep, p.stamp)
    for s in SCHEMES:
        p.stamp(f"cost {s.label}: " + ", ".join(
            f"{c.us_per_step:.1f}" for c in cost[s.key].values()) + " µs/step")
    p.save(cost=cost)


def _impacts(p: _Progress, plan: Plan) -> None:
    """Per clamp: the RK4 reference, then every scheme at every dt against it."""
    refs: dict[str, Reference] = {}
    impacts: dict[str, dict[str, dict[str, ImpactErrors]]] = {}
    for clamp in plan.clamps:
        ck = clamp_key(clamp)
        refs[ck] = reference_for(plan, clamp)
        p.stamp(f"reference ({ck}): RK4 at t_c/{plan.ref_steps}, uncertainty "
                f"{refs[ck].uncertainty:.1e}")
        impacts[ck] = {}
        for s in SCHEMES:
            impacts[ck][s.key] = {}
            for dt in plan.dts:
                r = impact_errors(plan, s, dt, clamp, refs[ck])
                impacts[ck][s.key][dt_key(dt)] = r
                p.stamp(f"impacts {ck} {s.label} dt={dt:.3g}: e_n {r.en_max:.1e}, "
                        f"ε_t {r.et_max:.1e}")
            p.save(reference=refs, impacts=impacts)


def _side_cases(p: _Progress, plan: Plan) -> None:
    """The incline and the conservative gas for the plan's side schemes."""
    incline: dict[str, dict[str, InclineErrors]] = {}
    drift: dict[str, dict[str, GasDrift]] = {}
    for s in SCHEMES:
        if s.key not in plan.side_schemes:
            continue
        incline[s.key], drift[s.key] = {}, {}
        for dt in plan.side_dts:
            inc = incline[s.key][dt_key(dt)] = incline_errors(plan, s, dt)
            gas = drift[s.key][dt_key(dt)] = gas_drift(plan, s, dt)
            p.stamp(f"incline/gas {s.label} dt={dt:.3g}: {inc.max:.1e}, drift "
                    f"{gas.drift_per_1e5:+.1e}")
        p.save(incline=incline, drift=drift)


def _drum_jobs(plan: Plan) -> list[tuple[Scheme, float, range]]:
    """(scheme, dt, seeds) of the drum runs: seed 0 at every scheme and drum dt, all seeds at
    the default, the reference seeds at ``ref_dt``."""
    jobs = [(s, dt, range(plan.seeds) if (s, dt) == (DEFAULT, DEFAULT_DT) else range(1))
            for s in SCHEMES for dt in plan.drum_dts]
    if DEFAULT_DT not in plan.drum_dts:
        jobs.append((DEFAULT, DEFAULT_DT, range(plan.seeds)))
    jobs.append((DEFAULT, plan.ref_dt, range(plan.ref_seeds)))
    return jobs


def _drum(p: _Progress, plan: Plan, prep: Prepared) -> None:
    """Every drum job; seeds of one (scheme, dt) share a simulation (one compile)."""
    from tmill.engine.simulation import Simulation

    runs: list[DrumRun] = []
    with tempfile.TemporaryDirectory(prefix="tmill-accuracy-") as tmp:
        for s, dt, seeds in _drum_jobs(plan):
            sim = None
            for seed in seeds:
                if sim is None and len(seeds) > 1:
                    fs = max(1, int(round(plan.frame_time / dt)))
                    sim = Simulation(drum_scene(plan, s, dt, fs, plan.drum_frames),
                                     track_dissipation=True)
                r = drum_run(plan, s, dt, prep, seed, Path(tmp), sim)
                runs.append(r)
                p.stamp(f"drum {s.label} dt={dt:.3g} seed {seed}: P̄ "
                        f"{fmt(r.pressure_mean, '.0f')} dyn, L0 {fmt(r.L0, '.2f')}, ledger "
                        f"{fmt(r.ledger.relative_residual, '+.1e')}, {r.wall_s:.0f} s")
                p.save(drum=replace(p.results.drum, runs=tuple(runs)))
            if sim is not None:
                sim.close()


def _cost_from_drum_runs(p: _Progress) -> None:
    """Without timing runs: the cost of each seed-0 drum run."""
    cost = {k: dict(v) for k, v in p.results.cost.items()}
    for r in p.results.drum.runs:
        if r.seed == 0:
            us = r.us_per_step_run
            cost.setdefault(r.scheme, {})[dt_key(r.dt)] = RunCost(us, 1e-6 * us / r.dt)
    p.save(cost=cost)


def run_study(out: Path, quick: bool = False, command: str = "",
              log: Callable[[str], None] | None = None) -> Results:
    """Run the whole study into ``out`` (results.json, accuracy.md, plots); returns the results."""
    log = log or (lambda m: print(m, file=sys.stderr, flush=True))
    out.mkdir(parents=True, exist_ok=True)
    plan = quick_plan() if quick else full_plan()
    plan = replace(plan, tc=smallest_pair_contact_time())
    t_start = time.perf_counter()
    p = _Progress(out, Results(_meta(command, quick, plan.tc), plan), log, t_start)
    prep = prepare_drum(plan, p.stamp)
    p.results = replace(p.results, drum=replace(p.results.drum, prep_seconds=prep.seconds))
    if plan.time_separately:
        _cost(p, plan, prep)
    _impacts(p, plan)
    _side_cases(p, plan)
    _drum(p, plan, prep)
    if plan.time_separately:
        p.save()
    else:
        _cost_from_drum_runs(p)
    write_report(out, p.results)
    p.stamp(f"wrote {out / 'accuracy.md'}")
    return p.results
