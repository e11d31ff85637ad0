"""Running the whole study: each part in turn, results.json rewritten after each, then the report.

Log lines go to ``log`` (the ``tmill.accuracy`` logger by default), stamped with the seconds
since the start; each part has a progress bar (:func:`tmill.progress.new_bar`). The drum runs,
independent of each other, go ``jobs`` at a time in spawned processes once the cost has been
timed alone (a process that ran Taichi must not fork).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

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
from tmill.progress import new_bar

log_ = logging.getLogger("tmill.accuracy")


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
    own_meta: bool = True  # the study's meta times this run (not: one part added to old results)

    def stamp(self, msg: str) -> None:
        self.log(f"[{time.perf_counter() - self.t_start:7.1f} s] {msg}")

    def save(self, **sections: object) -> None:
        if self.own_meta:
            meta = replace(self.results.meta, elapsed_s=time.perf_counter() - self.t_start)
            sections = {"meta": meta, **sections}
        self.results = replace(self.results, **sections)
        write_results(self.out, self.results)


def _cost(p: _Progress, plan: Plan, prep: Prepared) -> None:
    # One tick per warmed configuration and per timing round of them all.
    bar = new_bar(len(SCHEMES) * len(plan.dts) + plan.timing_repeats, "cost", unit="stage")
    try:
        cost = time_drum_all(plan, prep, p.stamp, tick=bar.update)
    finally:
        bar.close()
    for s in SCHEMES:
        p.stamp(f"cost {s.label}: " + ", ".join(
            f"{c.us_per_step:.1f}" for c in cost[s.key].values()) + " µs/step")
    p.save(cost=cost)


def _impacts(p: _Progress, plan: Plan) -> None:
    """Per clamp: the RK4 reference, then every scheme at every dt against it."""
    refs: dict[str, Reference] = {}
    impacts: dict[str, dict[str, dict[str, ImpactErrors]]] = {}
    bar = new_bar(len(plan.clamps) * len(SCHEMES) * len(plan.dts), "impacts", unit="case")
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
                bar.update()
                p.stamp(f"impacts {ck} {s.label} dt={dt:.3g}: e_n {r.en_max:.1e}, "
                        f"ε_t {r.et_max:.1e}")
            p.save(reference=refs, impacts=impacts)
    bar.close()


def _history(p: _Progress, plan: Plan) -> None:
    """The history laws: per law its references, then every scheme at every dt."""
    from tmill.bench.accuracy.history import history_errors, history_reference

    schemes = [s for s in SCHEMES if s.key in plan.history_schemes]
    bar = new_bar(len(plan.history_laws) * len(schemes) * len(plan.dts), "history laws",
                  unit="case")
    errs: dict[str, dict[str, dict]] = {}
    refs = {}
    for law in plan.history_laws:
        refs[law] = history_reference(plan, law)
        p.stamp(f"history {law}: reference uncertainty {refs[law].uncertainty:.1e}")
        errs[law] = {}
        for s in schemes:
            errs[law][s.key] = {}
            for dt in plan.dts:
                r = errs[law][s.key][dt_key(dt)] = history_errors(plan, law, s, dt, refs[law])
                bar.update()
                p.stamp(f"history {law} {s.label} dt={dt:.3g}: " + (
                    "refused by the dt bound" if r.refused else
                    f"e_n {r.en_max:.1e}, t_c {r.tc_max:.1e}, ε_t {r.et_max:.1e}"))
            p.save(history=errs, history_reference=refs)
    bar.close()


def run_history_only(out: Path, res: Results, command: str = "",
                     log: Callable[[str], None] | None = None) -> Results:
    """Only the history laws' part, added to the study ``res`` read from ``out``/results.json:
    the other parts keep what they measured, the plan's history fields and ``history_meta``
    are this run's; results.json and the report are rewritten."""
    log = log or (lambda m: log_.info("%s", m))
    fresh = full_plan() if not res.plan.quick else quick_plan()
    history_fields = {k: getattr(fresh, k) for k in ("history_laws", "history_schemes",
                                                    "history_headon", "history_oblique",
                                                    "history_ref_steps")}
    plan = replace(res.plan, **history_fields)
    t_start = time.perf_counter()
    meta = _meta(command, res.plan.quick, plan.tc)
    p = _Progress(out, replace(res, plan=plan, history={}, history_reference={},
                               history_meta=meta), log, t_start, own_meta=False)
    _history(p, plan)
    p.save(history_meta=replace(meta, elapsed_s=time.perf_counter() - t_start))
    write_report(out, p.results)
    p.stamp(f"wrote {out / 'accuracy.md'}")
    return p.results


def _side_cases(p: _Progress, plan: Plan) -> None:
    """The incline and the conservative gas for the plan's side schemes."""
    incline: dict[str, dict[str, InclineErrors]] = {}
    drift: dict[str, dict[str, GasDrift]] = {}
    side = [s for s in SCHEMES if s.key in plan.side_schemes]
    bar = new_bar(len(side) * len(plan.side_dts), "incline, gas", unit="case")
    for s in side:
        incline[s.key], drift[s.key] = {}, {}
        for dt in plan.side_dts:
            inc = incline[s.key][dt_key(dt)] = incline_errors(plan, s, dt)
            gas = drift[s.key][dt_key(dt)] = gas_drift(plan, s, dt)
            bar.update()
            p.stamp(f"incline/gas {s.label} dt={dt:.3g}: {inc.max:.1e}, drift "
                    f"{gas.drift_per_1e5:+.1e}")
        p.save(incline=incline, drift=drift)
    bar.close()


def _drum_jobs(plan: Plan) -> list[tuple[Scheme, float, range]]:
    """(scheme, dt, seeds) of the drum runs: seed 0 at every scheme and drum dt, all seeds at
    the default, the reference seeds at ``ref_dt``."""
    jobs = [(s, dt, range(plan.seeds) if (s, dt) == (DEFAULT, DEFAULT_DT) else range(1))
            for s in SCHEMES for dt in plan.drum_dts]
    if DEFAULT_DT not in plan.drum_dts:
        jobs.append((DEFAULT, DEFAULT_DT, range(plan.seeds)))
    jobs.append((DEFAULT, plan.ref_dt, range(plan.ref_seeds)))
    return jobs


def _drum_group(plan: Plan, s: Scheme, dt: float, seeds: range, prep: Prepared,
                tmp: Path) -> list[DrumRun]:
    """The drum runs of one (scheme, dt): its seeds share a simulation (one compile)."""
    from tmill.engine.simulation import Simulation

    sim = None
    if len(seeds) > 1:
        fs = max(1, int(round(plan.frame_time / dt)))
        sim = Simulation(drum_scene(plan, s, dt, fs, plan.drum_frames), track_dissipation=True)
    try:
        return [drum_run(plan, s, dt, prep, seed, tmp, sim) for seed in seeds]
    finally:
        if sim is not None:
            sim.close()


#: The parent's stop flag in a child (set by :func:`_child_init`).
_STOP: Any = None


def _child_init(stop: Any) -> None:
    """A spawned child ignores Ctrl-C while idle; :func:`_child_group` takes it while busy."""
    global _STOP
    _STOP = stop
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _child_group(*args: Any) -> list[DrumRun] | None:
    """:func:`_drum_group` in a child; None when Ctrl-C stopped it (the parent stops too) or
    came before it started (a group the pool had queued never saw the Ctrl-C)."""
    if _STOP.is_set():
        return None
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return _drum_group(*args)
    except KeyboardInterrupt:
        return None
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def default_jobs(plan: Plan) -> int:
    """Drum runs at a time by default: one per core when the cost is timed separately (the
    drum runs' own timings are then not the cost), else one: their timings are the cost."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        cores = os.cpu_count() or 1
    return max(1, min(cores, len(_drum_jobs(plan)))) if plan.time_separately else 1


def _drum(p: _Progress, plan: Plan, prep: Prepared, jobs: int) -> None:
    """Every drum job, ``jobs`` (scheme, dt) groups at a time; the results keep the plan's
    order whatever order the groups end in. A bar over the runs' steps."""
    groups = _drum_jobs(plan)
    done: dict[int, list[DrumRun]] = {}
    steps = [len(seeds) * max(1, int(round(plan.frame_time / dt))) * plan.drum_frames
             for _, dt, seeds in groups]
    bar = new_bar(sum(steps), "drum")

    def take(k: int, runs: list[DrumRun]) -> None:
        done[k] = runs
        bar.update(steps[k])
        for r in runs:
            p.stamp(f"drum {groups[k][0].label} dt={r.dt:.3g} seed {r.seed}: P̄ "
                    f"{fmt(r.pressure_mean, '.0f')} dyn, L0 {fmt(r.L0, '.2f')}, ledger "
                    f"{fmt(r.ledger.relative_residual, '+.1e')}, {r.wall_s:.0f} s")
        ordered = tuple(r for i in sorted(done) for r in done[i])
        p.save(drum=replace(p.results.drum, runs=ordered))

    with tempfile.TemporaryDirectory(prefix="tmill-accuracy-") as tmp:
        try:
            if jobs <= 1 or len(groups) <= 1:
                for k, (s, dt, seeds) in enumerate(groups):
                    take(k, _drum_group(plan, s, dt, seeds, prep, Path(tmp)))
            else:
                jobs = min(jobs, len(groups))
                shared = "" if plan.time_separately else (
                    "; their timings, this plan's cost, are taken sharing the cores")
                p.stamp(f"drum: {len(groups)} groups of runs, {jobs} at a time in spawned "
                        f"processes{shared}")
                _drum_parallel(groups, steps, plan, prep, Path(tmp), jobs, take)
        finally:
            bar.close()


def _drum_parallel(groups: list[tuple[Scheme, float, range]], steps: list[int], plan: Plan,
                   prep: Prepared, tmp: Path, jobs: int,
                   take: Callable[[int, list[DrumRun]], None]) -> None:
    """The groups in ``jobs`` spawned processes, the most ``steps`` first (the reference
    group alone is about half the work: started last it would run alone at the end);
    ``take(k, runs)`` as each ends."""
    ctx = multiprocessing.get_context("spawn")
    stop = ctx.Event()
    pool = ProcessPoolExecutor(max_workers=jobs, initializer=_child_init, initargs=(stop,),
                               mp_context=ctx)
    try:
        order = sorted(range(len(groups)), key=lambda k: -steps[k])
        futures = {pool.submit(_child_group, plan, *groups[k], prep, tmp): k for k in order}
        for f in as_completed(futures):
            runs = f.result()
            if runs is None:
                raise KeyboardInterrupt
            take(futures[f], runs)
    except BaseException:
        stop.set()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _cost_from_drum_runs(p: _Progress) -> None:
    """Without timing runs: the cost of each seed-0 drum run."""
    cost = {k: dict(v) for k, v in p.results.cost.items()}
    for r in p.results.drum.runs:
        if r.seed == 0:
            us = r.us_per_step_run
            cost.setdefault(r.scheme, {})[dt_key(r.dt)] = RunCost(us, 1e-6 * us / r.dt)
    p.save(cost=cost)


def run_study(out: Path, quick: bool = False, command: str = "",
              log: Callable[[str], None] | None = None, jobs: int | None = None) -> Results:
    """Run the whole study into ``out`` (results.json, accuracy.md, plots); returns the results.
    ``jobs``: drum runs at a time, each group of them in a spawned process (default
    :func:`default_jobs`); only their timings depend on it."""
    log = log or (lambda m: log_.info("%s", m))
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
    _history(p, plan)
    _side_cases(p, plan)
    _drum(p, plan, prep, jobs or default_jobs(plan))
    if plan.time_separately:
        p.save()
    else:
        _cost_from_drum_runs(p)
    write_report(out, p.results)
    p.stamp(f"wrote {out / 'accuracy.md'}")
    return p.results
