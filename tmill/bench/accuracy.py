"""``tmill accuracy``: error against cost for each integrator, and the recommendation it supports.

Schemes: Gear's 5th-order predictor–corrector with c₀ = 3/16 and 3/20, and velocity Verlet
(notes §5), each over a grid of time steps from ~t_c/11 to t_c/220 (t_c = 1.10·10⁻⁴ s, the
head-on contact time of the two smallest grains of the paper's drum). Cost is measured once per
(scheme, dt) on the 800-grain drum in steady rotation (wall time per step, median of repeated
segments; its inverse-dt scaling gives wall time per simulated second), so every error below is
plotted against what a production run at that dt costs. Errors:

- impacts (one scene per scheme, dt and clamp, all impacts at once, see
  :func:`tmill.validation.cases.impacts`): head-on e_n, t_c, ξ_max against the exact formulas
  (notes §2) over radii, speeds and the phase of first touch within a step, unclamped and clamped;
  oblique ε_t over g_t/g_n = 0.01…50 against an independent RK4 reference
  (:mod:`tmill.validation.reference`) and the exact limits (notes §3) at a small impact speed;
- the disc on an incline, rolling and sliding (notes §4);
- a conservative gas (μ = 0, no damping): energy drift per 10⁵ steps;
- the 800-grain drum at Ω = 10 rad/s: the paper's statistics over one revolution against a
  reference at dt = t_c/220, with their run-to-run spread, and the energy ledger.

The drum is prepared once (settle, spin up; cached under ``$TMILL_CACHE`` or ~/.cache/tmill)
and its state is carried to every scheme and dt by :func:`carry_state`. Results go to
``DIR/results.json`` as they are produced; ``DIR/accuracy.md`` and the plots are written from it
(``--replot`` redoes only that). Units are cgs throughout; costs in µs per step and in wall
seconds per simulated second.
"""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tmill.scene import Scene, load_scene
from tmill.validation.cases import Impact

# ----------------------------------------------------------------------------------------------
# What is studied
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scheme:
    """An integrator configuration: ``key`` for files, ``label`` for humans."""

    key: str
    scheme: str
    c0: float
    label: str


SCHEMES = (
    Scheme("gear5-c3_16", "gear5", 3.0 / 16.0, "Gear5 c₀=3/16"),
    Scheme("gear5-c3_20", "gear5", 3.0 / 20.0, "Gear5 c₀=3/20"),
    Scheme("verlet", "verlet", 3.0 / 20.0, "Verlet"),
)
DEFAULT = SCHEMES[1]  # the scene default: gear5, c₀ = 3/20, dt = 5 µs
DEFAULT_DT = 5.0e-6
COLOURS = {"gear5-c3_16": "tab:blue", "gear5-c3_20": "tab:orange", "verlet": "tab:green"}

#: Head-on geometries: (kind, R_a, R_b) in cm, the radii of the paper's drum (0.05…0.11 cm).
HEADON_GEOMETRIES = (("pair", 0.05, 0.05), ("pair", 0.05, 0.11), ("pair", 0.11, 0.11),
                     ("wall", 0.05, 0.0), ("wall", 0.11, 0.0))
#: Statistics of the drum compared with the reference: (summary key path, label, unit).
DRUM_STATS = (
    ("pressure_mean", "mean pressure", "dyn"),
    ("frac1000", "fraction P > 1000 dyn", ""),
    ("frac3000", "fraction P > 3000 dyn", ""),
    ("L0", "chain-length decay L₀", "grains"),
    ("com_angle_deg", "centre-of-mass angle", "°"),
)


@dataclass
class Plan:
    """Everything the study varies (cgs). ``quick`` is the < 60 s smoke version."""

    quick: bool
    dts: list[float]
    drum_dts: list[float]
    ref_dt: float
    seeds: int  # realisations at the default (scheme, dt), seed 0 included
    ref_seeds: int
    drum_frames: int
    frame_time: float
    prep_settle: float
    prep_spin: float
    drum_overrides: dict[str, Any]
    headon: list[Impact]
    oblique: list[Impact]
    limits: list[Impact]
    clamps: tuple[bool, ...]
    ref_steps: int
    incline_duration: float
    gas_steps: int
    gas_n: int
    side_schemes: tuple[str, ...]  # schemes for the incline and the gas
    side_dts: list[float]
    timing_span: float  # simulated seconds per timed segment
    timing_repeats: int
    time_separately: bool  # cost from dedicated timing runs (else from the drum runs)
    tc: float = 0.0  # filled in: t_c of the drum's smallest pair (s)
    notes: list[str] = field(default_factory=list)


RATIOS = [float(x) for x in np.geomspace(0.01, 50.0, 12)]


def full_plan() -> Plan:
    """The study behind docs/accuracy (about half an hour on two cores)."""
    phases = (0.125, 0.375, 0.625, 0.875)
    headon = [Impact(k, ra, rb, 10.0, 0.0, p) for k, ra, rb in HEADON_GEOMETRIES for p in phases]
    headon += [Impact("pair", 0.05, 0.05, v, 0.0, p) for v in (1.0, 100.0) for p in phases]
    oblique = [Impact(k, 0.08, 0.08 if k == "pair" else 0.0, 1.0, r, p)
               for k in ("pair", "wall") for r in RATIOS for p in (0.25, 0.75)]
    limits = [Impact(k, 0.08, 0.08 if k == "pair" else 0.0, 0.01, 0.01 * r, 0.5)
              for k in ("pair", "wall") for r in (0.01, 50.0)]
    dts = [1.0e-5, 7.0e-6, 5.0e-6, 3.5e-6, 2.5e-6, 1.75e-6, 1.25e-6, 8.0e-7, 5.0e-7]
    return Plan(
        quick=False, dts=dts, drum_dts=[1.0e-5, 7.0e-6, 5.0e-6, 2.5e-6, 1.25e-6], ref_dt=5.0e-7,
        seeds=6, ref_seeds=3, drum_frames=126, frame_time=0.01, prep_settle=0.5, prep_spin=1.0,
        drum_overrides={}, headon=headon, oblique=oblique, limits=limits, clamps=(False, True),
        ref_steps=2000, incline_duration=0.02, gas_steps=100_000, gas_n=40,
        side_schemes=tuple(s.key for s in SCHEMES), side_dts=dts, timing_span=0.004,
        timing_repeats=7, time_separately=True,
    )


def quick_plan() -> Plan:
    """A smoke version of every part: one dt, a few impacts, a tiny drum, so that it compiles
    only seven kernels (compiling dominates: ~2 s each) and finishes in < 60 s."""
    headon = [Impact("pair", 0.05, 0.05, 10.0, 0.0, p) for p in (0.25, 0.75)]
    headon.append(Impact("wall", 0.05, 0.0, 10.0, 0.0, 0.25))
    oblique = [Impact(k, 0.08, 0.08 if k == "pair" else 0.0, 1.0, r, 0.5)
               for k in ("pair", "wall") for r in (0.01, 0.3, 50.0)]
    return Plan(
        quick=True, dts=[5.0e-6], drum_dts=[], ref_dt=2.5e-6, seeds=2,
        ref_seeds=1, drum_frames=5, frame_time=0.005, prep_settle=0.0, prep_spin=0.0,
        drum_overrides={"grains.count": 40, "mill.diameter": 2.0},
        headon=headon, oblique=oblique, limits=[], clamps=(False,), ref_steps=300,
        incline_duration=0.002, gas_steps=5000, gas_n=12, side_schemes=(DEFAULT.key,),
        side_dts=[5.0e-6], timing_span=0.0, timing_repeats=1, time_separately=False,
        notes=["--quick: a smoke test of every part on tiny cases (one dt, a 40-grain drum "
               "from rest); its numbers are not evidence for anything"],
    )


# ----------------------------------------------------------------------------------------------
# The drum: preparation, carrying a state across schemes and time steps
# ----------------------------------------------------------------------------------------------


def drum_base() -> Path:
    from tmill.paths import scene_path

    return scene_path("mill-omega10.toml")


def drum_scene(plan: Plan, scheme: Scheme, dt: float, frame_steps: int = 1, frames: int = 0,
               prep: bool = False) -> Scene:
    """The paper's drum at Ω = 10 rad/s with this scheme and dt; the drum turns from step 0
    unless ``prep`` (then: settle, spin up, as the plan says)."""
    ov = dict(plan.drum_overrides)
    ov.update({
        "integrator.scheme": scheme.scheme, "integrator.gear_c0": scheme.c0,
        "integrator.dt": dt, "run.frame_interval": frame_steps * dt,
        "run.settle_time": plan.prep_settle if prep else 0.0,
        "run.spinup_time": plan.prep_spin if prep else 0.0,
        "run.measure_time": frames * frame_steps * dt,
    })
    return load_scene(drum_base(), overrides=ov)


def _cache_dir() -> Path:
    root = os.environ.get("TMILL_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "tmill")
    p = Path(root) / "accuracy"
    p.mkdir(parents=True, exist_ok=True)
    return p


@dataclass
class Prepared:
    """A drum state: Nordsieck array ``q`` (order, N, 3) scaled with time step ``dt`` (s)."""

    q: np.ndarray
    dt: float
    seconds: float  # wall time spent preparing (0 from the cache)


def prepare_drum(plan: Plan, log: Callable[[str], None]) -> Prepared:
    """Settle and spin up the drum with the default scheme and dt (cached by scene digest)."""
    from tmill.engine.simulation import Simulation, scene_digest

    sc = drum_scene(plan, DEFAULT, DEFAULT_DT, prep=True)
    if plan.prep_settle + plan.prep_spin == 0.0:
        return Prepared(_initial_q(sc), sc.dt, 0.0)
    cache = _cache_dir() / f"prep-{scene_digest(sc)}.npz"
    if cache.exists():
        with np.load(cache) as z:
            log(f"drum: prepared state from {cache}")
            return Prepared(z["q"], float(z["dt"]), 0.0)
    log(f"drum: preparing {sc.n} grains ({plan.prep_settle:g} s settle + {plan.prep_spin:g} s "
        "spin-up at the default scheme; cached afterwards)")
    t0 = time.perf_counter()
    sim = Simulation(sc)
    sim.steps_per_call = 5000
    sim.run(steps=sc.settle_steps + sc.spinup_steps)
    q = sim.checkpoint()["q"]
    sim.close()
    np.savez(cache, q=q, dt=DEFAULT_DT)
    return Prepared(q, DEFAULT_DT, time.perf_counter() - t0)


def _initial_q(sc: Scene) -> np.ndarray:
    q = np.zeros((6, sc.n, 3))
    q[0, :, :2] = sc.position
    q[1, :, :2] = sc.velocity * sc.dt
    return q


def carry_state(sim: Any, q_src: np.ndarray, dt_src: float, perturb_seed: int = 0,
                perturb_speed: float = 1e-4) -> None:
    """Put the state ``q_src`` (Nordsieck, scaled with ``dt_src``) into ``sim`` at step 0.

    ``q_k`` carries Δt^k: it is rescaled by (dt/dt_src)^k; orders the target scheme lacks are
    dropped and orders the source lacks start at zero (Verlet keeps x, vΔt, aΔt²/2, the first
    three Gear values). ``restore`` insists on the scene digest, so a checkpoint of ``sim``'s own
    scene is filled with the carried arrays (accumulators zeroed) and restored — the
    Verlet list is rebuilt at the carried positions. ``perturb_seed`` > 0 adds Gaussian velocity
    noise of ``perturb_speed`` cm/s per component: a different realisation of the same flow.
    """
    ck = sim.checkpoint()
    dst = ck["q"]
    ratio = sim.scene.dt / dt_src
    new = np.zeros_like(dst)
    for k in range(min(dst.shape[0], q_src.shape[0])):
        new[k] = q_src[k] * ratio**k
    if perturb_seed:
        rng = np.random.default_rng(perturb_seed)
        new[1, :, :2] += rng.normal(0.0, perturb_speed, new[1, :, :2].shape) * sim.scene.dt
    for key in ck:
        if key.startswith("acc_"):
            ck[key] = 0  # a reused simulation starts its ledger afresh
    # x_prev = x: the carried contacts are old ones, not crossings of the last step.
    ck.update(step=0, q=new, x_ref=new[0, :, :2].copy(), x_prev=new[0, :, :2].copy())
    sim.restore(ck)


# ----------------------------------------------------------------------------------------------
# Measurements
# ----------------------------------------------------------------------------------------------


def _k(dt: float) -> str:
    return f"{dt:.3g}"


def time_drum_all(plan: Plan, prep: Prepared,
                  log: Callable[[str], None]) -> dict[str, dict[str, dict[str, float]]]:
    """Cost of the drum at every (scheme, dt) of the plan: µs per step (the fastest of
    ``timing_repeats`` segments, and their median), CPU µs per step, wall s per simulated s,
    steps per Verlet-list rebuild.

    All simulations are built and warmed first, then timed round-robin, one segment each per
    round: other jobs on a shared machine come in bursts, and interleaving spreads a burst over
    all configurations instead of ruining one; the minimum over rounds is what the machine can
    do (contention only ever adds time).
    """
    from tmill.engine.simulation import Simulation

    sims = {}
    for s in SCHEMES:
        for dt in plan.dts:
            sim = Simulation(drum_scene(plan, s, dt))
            carry_state(sim, prep.q, prep.dt)
            n = max(3000, int(round(plan.timing_span / dt)))
            sim.run(steps=500)  # warm-up: compiles, touches the caches
            sims[(s.key, dt)] = (sim, n, sim.rebuilds, [], [])
        log(f"cost: {s.label} compiled and warmed at {len(plan.dts)} time steps")
    for k in range(plan.timing_repeats):
        for (_key, _dt), (sim, n, _r0, walls, cpus) in sims.items():
            t, c = time.perf_counter(), time.process_time()
            sim.run(steps=n)
            walls.append(time.perf_counter() - t)
            cpus.append(time.process_time() - c)
        log(f"cost: timing round {k + 1}/{plan.timing_repeats} done")
    out: dict[str, dict[str, dict[str, float]]] = {}
    for (key, dt), (sim, n, r0, walls, cpus) in sims.items():
        rebuilds = max(sim.rebuilds - r0, 1)
        sim.close()
        w = min(walls) / n
        out.setdefault(key, {})[_k(dt)] = {
            "us_per_step": 1e6 * w, "us_per_step_median": 1e6 * statistics.median(walls) / n,
            "cpu_us_per_step": 1e6 * min(cpus) / n, "s_per_sim_s": w / dt, "steps": n,
            "repeats": plan.timing_repeats, "steps_per_rebuild": n * len(walls) / rebuilds}
    return out


def impact_errors(plan: Plan, scheme: Scheme, dt: float, clamp: bool,
                  ref: dict[str, Any]) -> dict[str, Any]:
    """Run every impact of the plan at (scheme, dt, clamp); errors against exact and reference."""
    from tmill.validation.cases import impacts
    from tmill.validation.exact import HeadOn

    items = plan.headon + plan.oblique + plan.limits
    rs = impacts(items, dt, scheme.scheme, scheme.c0, clamp=clamp)
    nh, no = len(plan.headon), len(plan.oblique)
    en, tc, xi = [], [], []
    for r in rs[:nh]:
        ex = HeadOn(8.0e6, 800.0, r.meff, r.impact.g_n)
        en.append(r.restitution_n / ex.restitution(clamp) - 1.0)
        tc.append(r.contact_time / ex.contact_time(clamp) - 1.0)
        xi.append(r.max_overlap / ex.max_overlap - 1.0)
    en_a, tc_a, xi_a = np.array(en), np.array(tc), np.array(xi)
    # Speed invariance: the law is linear, so impacts differing only in speed must agree.
    groups: dict[tuple, list[float]] = {}
    for r, e in zip(rs[:nh], en, strict=True):
        it = r.impact
        groups.setdefault((it.kind, it.r_a, it.r_b, it.phase), []).append(e)
    spread = max((max(v) - min(v) for v in groups.values() if len(v) > 1), default=0.0)
    ref_et = np.array(ref["restitution_t"])
    eng_et = np.array([r.restitution_t for r in rs[nh:]])
    d_et = eng_et - ref_et
    obl = d_et[:no]
    out = {
        "en_max": float(np.abs(en_a).max()), "en_mean": float(en_a.mean()),
        "en_rms": float(np.sqrt((en_a**2).mean())),
        "tc_max": float(np.abs(tc_a).max()), "tc_mean": float(tc_a.mean()),
        "xi_max": float(np.abs(xi_a).max()), "xi_mean": float(xi_a.mean()),
        "speed_spread": float(spread),
        "et_max": float(np.abs(obl).max()) if obl.size else float("nan"),
        "et_rms": float(np.sqrt((obl**2).mean())) if obl.size else float("nan"),
        "et": eng_et.tolist(),
        "en_by_geometry": {},
    }
    for kind, ra, rb in HEADON_GEOMETRIES:
        sel = [q for q, r in enumerate(rs[:nh]) if (r.impact.kind, r.impact.r_a, r.impact.r_b)
               == (kind, ra, rb)]
        if sel:
            name = f"{kind} {ra:g}" + (f"/{rb:g}" if kind == "pair" else "")
            out["en_by_geometry"][name] = float(np.abs(en_a[sel]).max())
    return out


def reference_for(plan: Plan, clamp: bool) -> dict[str, Any]:
    """RK4 reference for the oblique and limit impacts, and its own convergence check."""
    from tmill.validation.reference import reference_impacts

    items = plan.oblique + plan.limits
    if not items:
        return {"restitution_t": [], "restitution_n": [], "uncertainty": 0.0}
    args = (np.array([it.kind == "wall" for it in items]), [it.r_a for it in items],
            [it.r_b for it in items], [it.g_n for it in items], [it.g_t for it in items])
    fine = reference_impacts(*args, clamp=clamp, steps_per_contact=plan.ref_steps)
    coarse = reference_impacts(*args, clamp=clamp, steps_per_contact=plan.ref_steps // 2)
    return {"restitution_t": fine.restitution_t.tolist(),
            "restitution_n": fine.restitution_n.tolist(),
            "uncertainty": float(np.abs(fine.restitution_t - coarse.restitution_t).max()),
            "steps_per_contact": plan.ref_steps}


def incline_errors(plan: Plan, scheme: Scheme, dt: float) -> dict[str, float]:
    """Relative errors of both incline regimes (notes §4), μ = 0.1, θ = 10° and 30°."""
    from tmill.validation import exact
    from tmill.validation.cases import inclines

    mu, radius, g = 0.1, 0.1, 981.0
    r = inclines(10.0, 30.0, mu, radius, g, plan.incline_duration, dt, scheme.scheme, scheme.c0)
    t1, t2 = math.radians(10.0), math.radians(30.0)
    a_slide, alpha = exact.incline_sliding(g, t2, mu, radius)
    errs = {
        "roll_acceleration": r.roll.acceleration / exact.incline_rolling_acceleration(g, t1) - 1,
        "creep_speed": r.roll.slip_speed / exact.incline_creep_speed(g, t1, 3000.0) - 1,
        "slide_acceleration": r.slide.acceleration / a_slide - 1,
        "slide_spin_acceleration": r.slide.spin_acceleration / alpha - 1,
    }
    errs["max"] = max(abs(v) for v in errs.values())
    return {k: float(v) for k, v in errs.items()}


def gas_drift(plan: Plan, scheme: Scheme, dt: float) -> dict[str, float]:
    """Energy drift of the conservative gas per 10⁵ steps (signed) and max |ΔE|/E."""
    from tmill.validation.cases import conservative_gas

    r = conservative_gas(dt, scheme.scheme, scheme.c0, n=plan.gas_n, steps=plan.gas_steps,
                         samples=20)
    return {"drift_per_1e5": r.drift, "max_error": r.max_error, "steps": plan.gas_steps}


def drum_run(plan: Plan, scheme: Scheme, dt: float, prep: Prepared, seed: int,
             workdir: Path, sim: Any = None) -> dict[str, Any]:
    """One revolution (``drum_frames`` × ``frame_time``) of the drum from the prepared state,
    frames recorded to a scratch run file and analysed with :class:`RunStatistics`; the energy
    ledger tracked (``track_dissipation=True``); guards on. ``sim``: a simulation of the same
    scene to reuse (saves a compile); it is left open, else a new one is made and closed."""
    from tmill import __version__
    from tmill.analysis.statistics import RunStatistics
    from tmill.engine.guards import guard_operations
    from tmill.engine.simulation import Simulation
    from tmill.io.runfile import RunMeta, RunWriter
    from tmill.runner import stored_scene

    frame_steps = max(1, int(round(plan.frame_time / dt)))
    sc = drum_scene(plan, scheme, dt, frame_steps, plan.drum_frames)
    own = sim is None
    if own:
        sim = Simulation(sc, track_dissipation=True)
    carry_state(sim, prep.q, prep.dt, perturb_seed=seed)
    sim.operations = guard_operations(sim)
    path = workdir / f"drum-{scheme.key}-{_k(dt)}-{seed}.h5"
    writer = RunWriter(path, RunMeta(scene=stored_scene(sc), scene_name=sc.name, dt=dt),
                       {"radius": sc.radius, "mass": sc.mass, "inertia": sc.inertia},
                       quantities=("position", "velocity", "omega", "pressure"), contacts=True,
                       overwrite=True, versions={"tmill": __version__})

    def ledger_row() -> list[float]:
        e = sim.energies()
        dn, dtg = sim.dissipated
        return [sim.time, e["kinetic_translational"] + e["kinetic_rotational"], e["potential"],
                e["elastic"], sim.wall_work, dn, dtg]

    rows = [ledger_row()]
    segs = []
    t_all = time.perf_counter()
    for _ in range(plan.drum_frames):
        t0 = time.perf_counter()
        sim.run(steps=frame_steps)
        segs.append(time.perf_counter() - t0)
        frame = sim.frame()
        ke = 0.5 * float(np.sum(frame.mass * np.sum(frame.velocity**2, axis=1)))
        ke += 0.5 * float(np.sum(frame.inertia * frame.omega**2))
        writer.append(frame, {"drum_omega": frame.drum_omega, "wall_torque": frame.wall_torque,
                              "wall_work": sim.wall_work, "kinetic_energy": ke})
        sim.reset_torque_average()
        rows.append(ledger_row())
    wall = time.perf_counter() - t_all
    writer.close("complete")
    if own:
        sim.close()
    summ = RunStatistics().compute(path).summary()
    path.unlink(missing_ok=True)
    led = np.array(rows)
    # One ledger per revolution (frames per turn rounded: 63 × 0.01 s = 1.003 turns at 10 rad/s).
    per_rev = max(1, int(round(2 * math.pi / sc.drum_omega / (frame_steps * dt))))
    cuts = list(range(0, plan.drum_frames + 1, per_rev))
    if cuts[-1] != plan.drum_frames and len(cuts) == 1:
        cuts.append(plan.drum_frames)
    revs = [_ledger(led, a, b) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    worst = max(revs, key=lambda g: abs(g["relative_residual"] or 0.0))
    frac = summ["pressure_fraction_above"]
    return {
        "scheme": scheme.key, "dt": dt, "seed": seed, "steps": frame_steps * plan.drum_frames,
        "sim_time": frame_steps * plan.drum_frames * dt, "wall_s": wall,
        "us_per_step_run": 1e6 * statistics.median(segs) / frame_steps,
        "pressure_mean": summ["pressure_mean"], "frac1000": frac.get("1000"),
        "frac3000": frac.get("3000"), "L0": summ["chain_length_decay"]["L0"],
        "L0_err": summ["chain_length_decay"]["L0_err"], "com_angle_deg": summ["com_angle_deg"],
        "kinetic_energy_mean": summ["kinetic_energy_mean"], "power_draw": summ["power_draw"],
        "chains_per_frame": summ["chains_per_frame"],
        "ledger": {**revs[0], "relative_residual": worst["relative_residual"],
                   "max_frame_residual_rel": max(g["max_frame_residual_rel"] or 0.0
                                                 for g in revs),
                   "revolutions": revs},
    }


def _ledger(led: np.ndarray, a: int, b: int) -> dict[str, float | None]:
    """Energy ledger between ledger rows a and b (columns: t, E_kin, E_pot, E_el, W, D_n, D_t),
    erg; the residual W − ΔE − D divided by the energy turned over, max(W, D) (in steady
    rotation W ≈ D; from rest W ≪ ΔE_pot), and the worst single frame interval's residual
    against the mean per interval."""
    work = led[b, 4] - led[a, 4]
    d_e = (led[b, 1:4] - led[a, 1:4]).sum()
    diss = (led[b, 5] - led[a, 5]) + (led[b, 6] - led[a, 6])
    seg = led[a:b + 1]
    per = np.diff(seg[:, 4]) - np.diff(seg[:, 1:4].sum(axis=1)) - np.diff(seg[:, 5] + seg[:, 6])
    scale = max(abs(work), diss)
    return {"t0": float(led[a, 0]), "t1": float(led[b, 0]), "wall_work": float(work),
            "delta_kinetic": float(led[b, 1] - led[a, 1]),
            "delta_potential": float(led[b, 2] - led[a, 2]),
            "delta_elastic": float(led[b, 3] - led[a, 3]),
            "dissipated_normal": float(led[b, 5] - led[a, 5]),
            "dissipated_tangential": float(led[b, 6] - led[a, 6]),
            "residual": float(work - d_e - diss),
            "relative_residual": float((work - d_e - diss) / scale) if scale else None,
            "max_frame_residual_rel": float(np.abs(per).max() / (scale / len(per)))
            if scale and len(per) else None}


# ----------------------------------------------------------------------------------------------
# The study
# ----------------------------------------------------------------------------------------------


def _git_commit() -> str:
    try:
        root = Path(__file__).resolve().parents[2]
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "tmill"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return out.stdout.strip() + (" (tmill/ has uncommitted changes)" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def run_study(out: Path, quick: bool = False, command: str = "",
              log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the whole study into ``out`` (results.json, accuracy.md, plots); returns the results."""
    import taichi as ti

    from tmill.scene import contact_time

    log = log or (lambda m: print(m, file=sys.stderr, flush=True))
    out.mkdir(parents=True, exist_ok=True)
    plan = quick_plan() if quick else full_plan()
    m = 2.5 * math.pi * 0.05**2
    plan.tc = contact_time({"stiffness": 8.0e6, "gamma_n": 800.0}, 0.5 * m)
    t_start = time.perf_counter()
    res: dict[str, Any] = {
        "meta": {"command": command, "quick": quick, "commit": _git_commit(),
                 "date": time.strftime("%Y-%m-%d %H:%M"), "tmill_cpu": platform.processor()
                 or platform.machine(), "cores": os.cpu_count(), "python": sys.version.split()[0],
                 "taichi": ".".join(map(str, ti.__version__)), "tc": plan.tc},
        "plan": _plan_json(plan), "cost": {}, "impacts": {}, "reference": {}, "incline": {},
        "drift": {}, "drum": {"runs": []},
    }

    def save() -> None:
        res["meta"]["elapsed_s"] = time.perf_counter() - t_start
        (out / "results.json").write_text(json.dumps(_clean(res), indent=1))

    def stamp(msg: str) -> None:
        log(f"[{time.perf_counter() - t_start:7.1f} s] {msg}")

    prep = prepare_drum(plan, stamp)
    res["drum"]["prep_seconds"] = prep.seconds
    if plan.time_separately:
        res["cost"] = time_drum_all(plan, prep, stamp)
        for s in SCHEMES:
            stamp(f"cost {s.label}: " + ", ".join(
                f"{c['us_per_step']:.1f}" for c in res["cost"][s.key].values()) + " µs/step")
        save()
    for clamp in plan.clamps:
        ck = "clamped" if clamp else "unclamped"
        res["reference"][ck] = reference_for(plan, clamp)
        stamp(f"reference ({ck}): RK4 at t_c/{plan.ref_steps}, uncertainty "
              f"{res['reference'][ck]['uncertainty']:.1e}")
        res["impacts"][ck] = {}
        for s in SCHEMES:
            res["impacts"][ck][s.key] = {}
            for dt in plan.dts:
                r = impact_errors(plan, s, dt, clamp, res["reference"][ck])
                res["impacts"][ck][s.key][_k(dt)] = r
                stamp(f"impacts {ck} {s.label} dt={dt:.3g}: e_n {r['en_max']:.1e}, "
                      f"ε_t {r['et_max']:.1e}")
            save()
    for s in SCHEMES:
        if s.key not in plan.side_schemes:
            continue
        res["incline"][s.key], res["drift"][s.key] = {}, {}
        for dt in plan.side_dts:
            res["incline"][s.key][_k(dt)] = incline_errors(plan, s, dt)
            res["drift"][s.key][_k(dt)] = gas_drift(plan, s, dt)
            stamp(f"incline/gas {s.label} dt={dt:.3g}: "
                  f"{res['incline'][s.key][_k(dt)]['max']:.1e}, drift "
                  f"{res['drift'][s.key][_k(dt)]['drift_per_1e5']:+.1e}")
        save()
    with tempfile.TemporaryDirectory(prefix="tmill-accuracy-") as tmp:
        work = Path(tmp)
        jobs = [(s, dt, range(plan.seeds) if (s, dt) == (DEFAULT, DEFAULT_DT) else range(1))
                for s in SCHEMES for dt in plan.drum_dts]
        if DEFAULT_DT not in plan.drum_dts:
            jobs.append((DEFAULT, DEFAULT_DT, range(plan.seeds)))
        jobs.append((DEFAULT, plan.ref_dt, range(plan.ref_seeds)))
        for s, dt, seeds in jobs:
            sim = None
            for seed in seeds:
                if sim is None and len(seeds) > 1:
                    from tmill.engine.simulation import Simulation

                    fs = max(1, int(round(plan.frame_time / dt)))
                    sim = Simulation(drum_scene(plan, s, dt, fs, plan.drum_frames),
                                     track_dissipation=True)
                r = drum_run(plan, s, dt, prep, seed, work, sim)
                res["drum"]["runs"].append(r)
                stamp(f"drum {s.label} dt={dt:.3g} seed {seed}: P̄ "
                      f"{_e(r['pressure_mean'], '.0f')} dyn, L0 {_e(r['L0'], '.2f')}, ledger "
                      f"{_e(r['ledger']['relative_residual'], '+.1e')}, {r['wall_s']:.0f} s")
                save()
            if sim is not None:
                sim.close()
    if not plan.time_separately:
        for r in res["drum"]["runs"]:
            if r["seed"] == 0:
                us = r["us_per_step_run"]
                res["cost"].setdefault(r["scheme"], {})[_k(r["dt"])] = {
                    "us_per_step": us, "s_per_sim_s": 1e-6 * us / r["dt"], "from": "drum run"}
    save()
    write_report(out, res)
    stamp(f"wrote {out / 'accuracy.md'}")
    return res


def _plan_json(plan: Plan) -> dict[str, Any]:
    d = asdict(plan)
    for k in ("headon", "oblique", "limits"):
        d[k] = [asdict(it) for it in getattr(plan, k)]
    return d


def _clean(v: Any) -> Any:
    """JSON-ready: NaN/inf → None, numpy scalars → Python."""
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


# ----------------------------------------------------------------------------------------------
# Analysis of the results: drum noise, criteria, recommendation
# ----------------------------------------------------------------------------------------------


def _cost(res: dict[str, Any], key: str, dt: float) -> dict[str, float] | None:
    return res["cost"].get(key, {}).get(_k(dt))


def drum_comparison(res: dict[str, Any]) -> dict[str, Any]:
    """Per statistic: reference mean (over reference seeds), the single-run spread σ (standard
    deviation over the seeds at the default scheme and dt), and for every (scheme, dt) its
    value, the difference to the reference and that difference in units of σ_Δ = σ √(1 + 1/n_ref)
    (a single run against the mean of n_ref reference runs, both with spread σ)."""
    runs = res["drum"]["runs"]
    ref_dt = res["plan"]["ref_dt"]
    ref = [r for r in runs if r["scheme"] == DEFAULT.key and _k(r["dt"]) == _k(ref_dt)]
    seeds = [r for r in runs if r["scheme"] == DEFAULT.key and _k(r["dt"]) == _k(DEFAULT_DT)]
    out: dict[str, Any] = {"stats": {}, "runs": [], "n_ref": len(ref), "n_seeds": len(seeds)}
    for key, label, unit in DRUM_STATS:
        rv = np.array([r[key] for r in ref if r[key] is not None], dtype=float)
        sv = np.array([r[key] for r in seeds if r[key] is not None], dtype=float)
        sigma = float(sv.std(ddof=1)) if sv.size >= 2 else float("nan")
        out["stats"][key] = {"label": label, "unit": unit,
                             "ref_mean": float(rv.mean()) if rv.size else float("nan"),
                             "ref_values": rv.tolist(), "seed_values": sv.tolist(),
                             "sigma": sigma}
    for r in runs:
        if r["seed"] != 0 or _k(r["dt"]) == _k(ref_dt):
            continue
        row = {"scheme": r["scheme"], "dt": r["dt"], "z": {}, "delta": {}, "value": {}}
        for key, _label, _unit in DRUM_STATS:
            st = out["stats"][key]
            sig_d = st["sigma"] * math.sqrt(1.0 + 1.0 / max(len(st["ref_values"]), 1))
            v = r[key]
            d = (v - st["ref_mean"]) if v is not None else float("nan")
            row["value"][key] = v
            row["delta"][key] = d
            row["z"][key] = d / sig_d if sig_d and math.isfinite(sig_d) else float("nan")
        z = [abs(x) for x in row["z"].values() if math.isfinite(x)]
        row["z_max"] = max(z) if z else float("nan")
        row["ledger"] = r["ledger"]["relative_residual"]
        out["runs"].append(row)
    return out


def _get(res: dict[str, Any], section: str, key: str, dt: float, clamp: str | None = None):
    d = res[section]
    if clamp is not None:
        d = d.get(clamp, {})
    return d.get(key, {}).get(_k(dt))


def contact_error(res: dict[str, Any], key: str, dt: float) -> dict[str, float]:
    """Worst contact-level errors at (scheme, dt): e_n, t_c, ξ_max (relative, both clamps),
    ε_t (absolute, vs reference), incline (relative). NaN where not measured."""
    out = {"en": 0.0, "tc": 0.0, "xi": 0.0, "et": 0.0}
    seen = False
    for ck in res["impacts"]:
        r = _get(res, "impacts", key, dt, ck)
        if r is None:
            continue
        seen = True
        out["en"] = max(out["en"], r["en_max"])
        out["tc"] = max(out["tc"], r["tc_max"])
        out["xi"] = max(out["xi"], r["xi_max"])
        if r["et_max"] is not None:
            out["et"] = max(out["et"], r["et_max"])
    if not seen:
        out = {k: float("nan") for k in out}
    inc = _get(res, "incline", key, dt)
    out["incline"] = inc["max"] if inc else float("nan")
    dr = _get(res, "drift", key, dt)
    out["drift"] = abs(dr["drift_per_1e5"]) if dr else float("nan")
    return out


#: Accuracy targets of the recommendation: worst relative error of e_n, t_c, ξ_max, the
#: incline, and absolute error of ε_t, at every impact radius, speed and touch phase.
TARGETS = (1e-2, 3e-3, 1e-3)


def recommend(res: dict[str, Any]) -> dict[str, Any]:
    """For each target: per scheme the largest dt of the grid that meets it together with every
    smaller dt (errors are not monotone in dt, see the report) and at which the drum's energy
    ledger, where measured, closes; its cost, and the cheapest."""
    dts = sorted(res["plan"]["dts"])
    # A dt at which Gear's drum ledger fails is out, however small its contact-level errors:
    # Gear's converged residual is ≤ 10⁻⁵, so a failure marks the friction chatter (see the
    # report). Verlet's residual is its smooth first-order error, judged by the drum target.
    broken = {(r["scheme"], _k(r["dt"])) for r in res["drum"]["runs"]
              if r["scheme"] != "verlet" and r["ledger"]["relative_residual"] is not None
              and abs(r["ledger"]["relative_residual"]) > LEDGER_TOL}
    out: dict[str, Any] = {}
    for tol in TARGETS:
        per: dict[str, Any] = {}
        for s in SCHEMES:
            best = None
            for dt in dts:  # ascending: stop at the first failure
                e = contact_error(res, s.key, dt)
                vals = [e[k] for k in ("en", "tc", "xi", "et", "incline") if math.isfinite(e[k])]
                if not vals or max(vals) > tol or (s.key, _k(dt)) in broken:
                    break
                best = dt
            c = _cost(res, s.key, best) if best is not None else None
            per[s.key] = {"dt": best, "cost": c["s_per_sim_s"] if c else None,
                          "us_per_step": c["us_per_step"] if c else None}
        ok = [(v["cost"], k) for k, v in per.items() if v["cost"] is not None]
        out[f"{tol:g}"] = {"per_scheme": per, "cheapest": min(ok)[1] if ok else None}
    return out


#: Drum-level target: every paper statistic within Z_TOL σ_Δ of the reference, the energy ledger
#: closed to LEDGER_TOL per revolution, and contact-level errors ≤ DRUM_CONTACT_TOL. Z_TOL = 3:
#: σ comes from six runs and five statistics are compared, so |z| ≈ 2–3 happens by chance
#: (Student t, 5 degrees of freedom: P(|t| > 3) ≈ 3 % per statistic, ~14 % for the largest of
#: five); a real effect (Gear at 10 µs) shows as 6–7 σ.
Z_TOL, LEDGER_TOL, DRUM_CONTACT_TOL = 3.0, 1e-3, 1e-2


def recommend_drum(res: dict[str, Any], comp: dict[str, Any]) -> dict[str, Any]:
    """Among the drum runs: which (scheme, dt) meet the drum-level target, and the cheapest."""
    rows = []
    for r in comp["runs"]:
        e = contact_error(res, r["scheme"], r["dt"])
        worst = max(v for k, v in e.items() if k != "drift" and math.isfinite(v))
        c = _cost(res, r["scheme"], r["dt"])
        ok = (math.isfinite(r["z_max"]) and r["z_max"] < Z_TOL and r["ledger"] is not None
              and abs(r["ledger"]) < LEDGER_TOL and worst <= DRUM_CONTACT_TOL)
        rows.append({"scheme": r["scheme"], "dt": r["dt"], "ok": ok, "z_max": r["z_max"],
                     "ledger": r["ledger"], "contact": worst,
                     "cost": c["s_per_sim_s"] if c else None})
    good = [x for x in rows if x["ok"] and x["cost"] is not None]
    best = min(good, key=lambda x: x["cost"]) if good else None
    return {"rows": rows, "best": best}


# ----------------------------------------------------------------------------------------------
# Plots
# ----------------------------------------------------------------------------------------------


def _series(res: dict[str, Any], key: str, dts: list[float], f: Callable[[float], float | None]):
    xs, ys, ss = [], [], []
    for dt in dts:
        c = _cost(res, key, dt)
        y = f(dt)
        if c is None or y is None or not math.isfinite(y) or y <= 0:
            continue
        xs.append(c["s_per_sim_s"])
        ys.append(y)
        ss.append(res["meta"]["tc"] / dt)
    return xs, ys, ss


def _ticks(ax: Any) -> None:
    """Plain decade labels on log axes: matplotlib's minor labels (3×10⁰ 4×10⁰ …) collide."""
    from matplotlib.ticker import NullFormatter

    for axis in (ax.xaxis, ax.yaxis):
        if axis.get_scale() == "log":
            axis.set_minor_formatter(NullFormatter())


def _loglog(ax: Any, res: dict[str, Any], dts: list[float], getter: Callable, title: str,
            ylabel: str, annotate: bool = False) -> None:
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
    ax.grid(True, which="both", alpha=0.3)
    ax.tick_params(labelsize=7)
    _ticks(ax)


def write_plots(out: Path, res: dict[str, Any]) -> list[str]:
    """All figures of the report (PNG, 130 dpi); returns their file names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dts = sorted(res["plan"]["dts"])
    names = []
    tc = res["meta"]["tc"]

    # Cost.
    fig, axs = plt.subplots(1, 2, figsize=(9, 3.6))
    for s in SCHEMES:
        pts = [(dt, _cost(res, s.key, dt)) for dt in dts]
        pts = [(dt, c) for dt, c in pts if c]
        if not pts:
            continue
        axs[0].semilogx([tc / dt for dt, _ in pts], [c["us_per_step"] for _, c in pts], "o-",
                        color=COLOURS[s.key], label=s.label, ms=4)
        axs[1].loglog([tc / dt for dt, _ in pts], [c["s_per_sim_s"] for _, c in pts], "o-",
                      color=COLOURS[s.key], label=s.label, ms=4)
    axs[0].set_ylabel("µs per step", fontsize=8)
    axs[1].set_ylabel("wall s per simulated s", fontsize=8)
    for ax in axs:
        ax.set_xlabel(f"steps per contact  t_c/dt  (t_c = {tc:.3g} s)", fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
        ax.tick_params(labelsize=7)
        _ticks(ax)
    axs[0].legend(fontsize=7)
    fig.suptitle("Cost of the 800-grain drum at Ω = 10 rad/s", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "cost.png", dpi=130)
    plt.close(fig)
    names.append("cost.png")

    # Head-on.
    clamps = list(res["impacts"])
    if clamps:
        fig, axs = plt.subplots(len(clamps), 3, figsize=(11, 3.3 * len(clamps)), squeeze=False)
        for row, ck in enumerate(clamps):
            for col, (q, lab) in enumerate((("en_max", "e_n"), ("tc_max", "t_c"),
                                            ("xi_max", "ξ_max"))):
                ax = axs[row, col]
                _loglog(ax, res, dts, lambda key, dt, q=q, ck=ck: (
                    _get(res, "impacts", key, dt, ck) or {}).get(q),
                        f"head-on {lab}, {ck}: worst |relative error|", "|error|",
                        annotate=(col == 0 and row == 0))
                if q == "en_max":
                    # The force jumps at touch (and, unclamped, at release): sampled plainly, the
                    # error of e_n would be first order, bounded by about γ_N dt; draw that line
                    # for reference (the crossing correction removes most of it).
                    xs = [c["s_per_sim_s"] for dt in dts if (c := _cost(res, DEFAULT.key, dt))]
                    gs = [800.0 * dt for dt in dts if _cost(res, DEFAULT.key, dt)]
                    if xs:
                        ax.loglog(xs, gs, "k:", lw=1, label="γ_N dt")
                ax.legend(fontsize=6)
        fig.tight_layout()
        fig.savefig(out / "headon.png", dpi=130)
        plt.close(fig)
        names.append("headon.png")

    # Oblique: ε_t against g_t/g_n, and its error against cost.
    if res["reference"] and res["plan"]["oblique"]:
        from tmill.validation import exact

        fig, axs = plt.subplots(1, 2, figsize=(11, 3.8))
        obl = res["plan"]["oblique"]
        ax = axs[0]
        for ck, ls in (("unclamped", "-"), ("clamped", "--")):
            ref = res["reference"].get(ck)
            if not ref:
                continue
            for kind, mk in (("pair", "o"), ("wall", "s")):
                sel = [q for q, it in enumerate(obl) if it["kind"] == kind and it["phase"] ==
                       obl[0]["phase"]]
                x = [obl[q]["g_t"] / obl[q]["g_n"] for q in sel]
                ax.semilogx(x, [ref["restitution_t"][q] for q in sel], ls, color="k", lw=0.8,
                            label=f"RK4 reference, {kind}, {ck}")
                eng = (_get(res, "impacts", DEFAULT.key, DEFAULT_DT, ck) or {}).get("et")
                if eng:
                    ax.semilogx(x, [eng[q] for q in sel], mk, color=COLOURS[DEFAULT.key], ms=3,
                                mfc="none" if ck == "clamped" else None,
                                label=f"{DEFAULT.label} dt={DEFAULT_DT:g}, {kind}, {ck}")
        r08 = 0.08
        m = 2.5 * math.pi * r08**2
        for meff in (0.5 * m, m):
            h = exact.HeadOn(8e6, 800.0, meff, 1.0)
            ax.axhline(exact.sticking_tangential_restitution(3000.0, h.contact_time()),
                       color="grey", lw=0.6, ls=":")
            xr = np.geomspace(3.0, 50.0, 40)  # the sliding limit is ≥ 0 only from ~3μ(1+e_n)
            ax.semilogx(xr, exact.sliding_tangential_restitution(0.5, h.restitution(True), 1.0,
                                                                 xr), ":", color="grey", lw=0.6)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("g_t / g_n  (g_n = 1 cm/s, R = 0.08 cm)", fontsize=8)
        ax.set_ylabel("ε_t = g_t' / g_t", fontsize=8)
        ax.set_title("Tangential restitution; dotted: exact limits (notes §3)", fontsize=9)
        ax.legend(fontsize=5, ncol=2)
        ax.grid(True, which="both", alpha=0.3)
        ax.tick_params(labelsize=7)
        _ticks(ax)
        _loglog(axs[1], res, dts, lambda key, dt: max(
            ((_get(res, "impacts", key, dt, ck) or {}).get("et_max") or 0.0)
            for ck in res["impacts"]), "oblique: max |ε_t − reference| over g_t/g_n, both "
            "geometries and clamps", "|error|")
        unc = max(v["uncertainty"] for v in res["reference"].values())
        axs[1].axhline(max(unc, 1e-12), color="k", ls=":", lw=0.8, label="reference uncertainty")
        axs[1].legend(fontsize=6)
        fig.tight_layout()
        fig.savefig(out / "oblique.png", dpi=130)
        plt.close(fig)
        names.append("oblique.png")

    # Incline and drift.
    if res["incline"]:
        fig, axs = plt.subplots(1, 2, figsize=(10, 3.6))
        _loglog(axs[0], res, dts, lambda key, dt: (_get(res, "incline", key, dt) or {}).get("max"),
                "disc on incline (roll 10°, slide 30°, μ = 0.1): worst |rel. error|", "|error|")
        _loglog(axs[1], res, dts, lambda key, dt: abs((_get(res, "drift", key, dt) or {}).get(
            "drift_per_1e5") or 0.0), "conservative gas: |energy drift| per 10⁵ steps",
            "|ΔE/E| per 10⁵ steps")
        for ax in axs:
            ax.legend(fontsize=6)
        fig.tight_layout()
        fig.savefig(out / "incline_drift.png", dpi=130)
        plt.close(fig)
        names.append("incline_drift.png")

    # Drum.
    comp = drum_comparison(res)
    if comp["runs"]:
        fig, axs = plt.subplots(2, 3, figsize=(12, 6.4))
        for ax, (key, label, unit) in zip(axs.flat, DRUM_STATS, strict=False):
            st = comp["stats"][key]
            for s in SCHEMES:
                pts = [(r["dt"], r["value"][key]) for r in comp["runs"] if r["scheme"] == s.key
                       and r["value"][key] is not None]
                pts = [(_cost(res, s.key, dt), v) for dt, v in pts]
                pts = [(c["s_per_sim_s"], v) for c, v in pts if c]
                if pts:
                    pts.sort()
                    ax.semilogx(*zip(*pts, strict=True), "o-", color=COLOURS[s.key], ms=4,
                                label=s.label)
            mu, sg = st["ref_mean"], st["sigma"]
            if math.isfinite(mu):
                ax.axhline(mu, color="k", lw=1, label=f"reference dt = {res['plan']['ref_dt']:g}")
                if math.isfinite(sg):
                    ax.axhspan(mu - 2 * sg, mu + 2 * sg, color="k", alpha=0.1,
                               label="± 2σ (seed spread)")
            for v in st["ref_values"]:
                ax.axhline(v, color="k", lw=0.5, ls=":")
            ax.set_title(f"{label}" + (f" ({unit})" if unit else ""), fontsize=9)
            ax.set_xlabel("cost: wall s per simulated s", fontsize=8)
            ax.grid(True, which="both", alpha=0.3)
            ax.tick_params(labelsize=7)
            _ticks(ax)
        axs.flat[0].legend(fontsize=6)
        ax = axs.flat[5]
        for s in SCHEMES:
            pts = [(r["dt"], abs(r["ledger"] or 0.0)) for r in comp["runs"] if r["scheme"] == s.key]
            pts = [(_cost(res, s.key, dt), v) for dt, v in pts]
            pts = sorted((c["s_per_sim_s"], v) for c, v in pts if c and v > 0)
            if pts:
                ax.loglog(*zip(*pts, strict=True), "o-", color=COLOURS[s.key], ms=4, label=s.label)
        ax.set_title("energy ledger: |W − ΔE − D| / W, worst revolution", fontsize=9)
        ax.set_xlabel("cost: wall s per simulated s", fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
        ax.tick_params(labelsize=7)
        _ticks(ax)
        turns = res["plan"]["drum_frames"] * res["plan"]["frame_time"] * 10.0 / (2 * math.pi)
        fig.suptitle(f"800-grain drum, Ω = 10 rad/s, {turns:.2g} revolutions per run; band: "
                     "reference ± 2σ (one run)", fontsize=10)
        fig.tight_layout()
        fig.savefig(out / "drum.png", dpi=130)
        plt.close(fig)
        names.append("drum.png")
    return names


# ----------------------------------------------------------------------------------------------
# The report
# ----------------------------------------------------------------------------------------------


def _e(v: float | None, spec: str = ".1e") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return format(v, spec)


def write_report(out: Path, res: dict[str, Any]) -> Path:
    """accuracy.md and the plots from ``res`` (the content of results.json)."""
    names = write_plots(out, res)
    meta, plan = res["meta"], res["plan"]
    tc = meta["tc"]
    dts = sorted(plan["dts"], reverse=True)  # coarse to fine, as the plots read right to left
    comp = drum_comparison(res)
    rec = recommend(res)
    label = {s.key: s.label for s in SCHEMES}
    L: list[str] = []
    add = L.append
    add("# Accuracy against cost: Gear5 (c₀ = 3/16, 3/20) and velocity Verlet\n")
    add(f"Generated by `{meta['command'] or 'tmill accuracy'}` on {meta['date']} (tmill commit "
        f"{meta['commit']}, Taichi {meta['taichi']}, Python {meta['python']}, {meta['cores']} "
        f"CPU cores shared with other work; {meta.get('elapsed_s', 0) / 60:.0f} min). Raw numbers: "
        "[results.json](results.json). Units: cgs.\n")
    for n in plan.get("notes", []):
        add(f"> **Note:** {n}\n")
    add(f"t_c = {tc:.3g} s is the head-on contact time of the two smallest grains of the paper's "
        "drum (R = 0.05 cm, disc masses); **S = t_c/dt** is the number of steps per such "
        "contact (larger grains and wall contacts last up to 3× longer). **Cost** is measured "
        "on the 800-grain drum in steady rotation at Ω = 10 rad/s (µs per step, median of "
        f"{plan['timing_repeats']} rounds, each timing one segment of ≥ 3000 steps and ≥ "
        f"{plan['timing_span']:g} s simulated of every configuration in turn, one serial CPU "
        "thread, the scene's kernel without the dissipation ledger); the plots use wall seconds "
        "per simulated second = (s per step)/dt. The machine has 2 cores shared with other "
        "jobs; the fastest of the rounds is reported because contention only adds time, and "
        "interleaving spreads a burst of it over all configurations.\n")

    # Headline table.
    add("## Headline\n")
    add("Worst errors over every case of the study (all radii, speeds and touch phases; both "
        "the unclamped and the clamped normal force). e_n, t_c, ξ_max, incline: relative; ε_t: "
        "absolute, against the RK4 reference; drift: conservative gas per 10⁵ steps; drum: the "
        "largest |Δ|/σ_Δ of the five paper statistics against the reference runs (σ_Δ from the "
        "seed spread; up to ~3 is noise, see below) and the energy-ledger residual for the "
        "worst revolution. Blank: not run in the drum.\n")
    add("| scheme | dt (s) | S | µs/step | s per sim. s | e_n | t_c | ξ_max | ε_t | incline | "
        "drift | drum max |z| | ledger |")
    add("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for s in SCHEMES:
        for dt in dts:
            c = _cost(res, s.key, dt) or {}
            e = contact_error(res, s.key, dt)
            drow = next((r for r in comp["runs"] if r["scheme"] == s.key and _k(r["dt"]) ==
                         _k(dt)), None)
            add(f"| {s.label} | {dt:.3g} | {tc / dt:.0f} | {_e(c.get('us_per_step'), '.0f')} | "
                f"{_e(c.get('s_per_sim_s'), '.0f')} | {_e(e['en'])} | {_e(e['tc'])} | "
                f"{_e(e['xi'])} | {_e(e['et'])} | {_e(e['incline'])} | {_e(e['drift'])} | "
                f"{_e(drow['z_max'], '.1f') if drow else ''} | "
                f"{_e(abs(drow['ledger']) if drow and drow['ledger'] is not None else None)} |")
    add("")
    for n in names:
        add(f"![{n}]({n})\n")

    # Recommendation early summary is at the end; the sections follow.
    add("## Head-on collisions (notes §2)\n")
    add("Impacts of two discs (R = 0.05/0.05, 0.05/0.11, 0.11/0.11 cm) and of one disc on a "
        "flat wall (R = 0.05, 0.11 cm) at 10 cm/s, each with first touch at four phases within "
        "a step (0.125 … 0.875), plus 1 and 100 cm/s for the smallest pair; e_n read 60+ steps "
        "after release (Gear's higher orders relax, notes §5), t_c from a quadratic through "
        "the samples around release, ξ_max from a parabola. Errors relative to the exact "
        "formulas.\n")
    for ck in res["impacts"]:
        add(f"**{ck}** (worst |error| / mean error of e_n over all impacts):\n")
        add("| scheme | " + " | ".join(f"S={tc / dt:.0f}" for dt in dts) + " |")
        add("|---|" + "---|" * len(dts))
        for s in SCHEMES:
            cells = []
            for dt in dts:
                r = _get(res, "impacts", s.key, dt, ck)
                cells.append(f"{_e(r['en_max'])} / {_e(r['en_mean'], '+.1e')}" if r else "–")
            add(f"| {s.label} e_n | " + " | ".join(cells) + " |")
            cells = [_e((_get(res, "impacts", s.key, dt, ck) or {}).get("tc_max")) for dt in dts]
            add(f"| {s.label} t_c | " + " | ".join(cells) + " |")
        spread = max((r["speed_spread"] for v in res["impacts"][ck].values() for r in v.values()),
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

    if res["reference"]:
        add("## Oblique collisions (notes §3)\n")
        add("ε_t = g_t'/g_t over g_t/g_n = 0.01 … 50 at g_n = 1 cm/s (R = 0.08 cm; two discs and "
            "disc on wall; two touch phases), against an independent RK4 integration of the same "
            "law from exact first touch to bisected release "
            f"({plan['ref_steps']} steps per contact, sub-stepped where the friction law "
            "switches; its uncertainty, the change when the step is doubled, is "
            + ", ".join(f"{k} {_e(v['uncertainty'])}" for k, v in res["reference"].items())
            + ").\n")
        lim = plan["limits"]
        if lim:
            add("Exact limits at small impact speed (g_n = 0.01 cm/s), reference and engine at "
                f"the default scheme and dt = {DEFAULT_DT:g} s:\n")
            add("| geometry | g_t/g_n | clamp | exact limit | RK4 reference | engine |")
            add("|---|---|---|---|---|---|")
            from tmill.validation import exact

            n_obl = len(plan["oblique"])
            for ck in res["reference"]:
                ref = res["reference"][ck]
                eng = (_get(res, "impacts", DEFAULT.key, DEFAULT_DT, ck) or {}).get("et")
                for q, it in enumerate(lim):
                    m = 2.5 * math.pi * it["r_a"] ** 2
                    meff = m if it["kind"] == "wall" else 0.5 * m
                    h = exact.HeadOn(8e6, 800.0, meff, it["g_n"])
                    ratio = it["g_t"] / it["g_n"]
                    clamp = ck == "clamped"
                    if ratio < 1:
                        limv = exact.sticking_tangential_restitution(3000.0, h.contact_time(clamp))
                        lname = "exp(−3γ_T t_c)"
                    else:
                        limv = exact.sliding_tangential_restitution(0.5, h.restitution(clamp),
                                                                    it["g_n"], it["g_t"])
                        lname = "1 − 3μ(1+e_n)g_n/g_t"
                    e_v = eng[n_obl + q] if eng else None
                    add(f"| {it['kind']} | {ratio:g} | {ck} | {limv:.5f} ({lname}) | "
                        f"{ref['restitution_t'][n_obl + q]:.5f} | {_e(e_v, '.5f')} |")
            add("\nThe sliding limit is derived for a clamped F_N (with the unclamped force the "
                "friction cap μ|F_N| also acts during the attractive end of the contact, so the "
                "impulse is larger); the sticking limit holds for g_t/g_n → 0 (near F_N = 0 the "
                "cap vanishes and every contact slides for a sliver of time, worth ~4·10⁻⁴ at "
                "g_t/g_n = 0.01). For two discs the normal turns during contact; at g_n = 1 cm/s "
                "and g_t/g_n = 50 this already moves ε_t by ~10⁻², which is why the limits are "
                "checked at 0.01 cm/s (notes §3).\n")
        add("The ε_t error stays first order: the crossing correction is applied to the normal "
            "force only (correcting the capped friction the same way doubled its worst error, "
            "docs/model.md), so friction acts for a whole number of steps, and in the sticking "
            "regime each step more or less changes "
            "ε_t by a factor exp(±3γ_T dt) (±4.5 % at 5 µs); which way it rounds depends on the "
            "touch phase and on t_c/dt, so the error is not monotone in dt and averages out "
            "over many contacts.\n")

    if res["incline"]:
        add("## Disc on an incline (notes §4) and energy drift of a conservative gas\n")
        add("Incline: two discs (R = 0.1 cm, μ = 0.1) on walls at 10° (rolls: tan θ < 3μ) and "
            "30° (slides), released from rest at their equilibrium overlap; accelerations, creep "
            "speed and spin acceleration over 0.75 × "
            f"{plan['incline_duration']:g} s, relative to the exact values. Gas: "
            f"{plan['gas_n']} discs (R = 0.05…0.11 cm) at ~10 cm/s in a 2 cm box, μ = 0, no "
            f"damping, {plan['gas_steps']} steps; drift = least-squares slope of ΔE/E₀ per "
            "10⁵ steps (signed: + means energy is created).\n")
        add("| scheme | quantity | " + " | ".join(f"S={tc / dt:.0f}" for dt in dts) + " |")
        add("|---|---|" + "---|" * len(dts))
        for s in SCHEMES:
            if s.key not in res["incline"]:
                continue
            add(f"| {s.label} | incline max | " + " | ".join(
                _e((_get(res, "incline", s.key, dt) or {}).get("max")) for dt in dts) + " |")
            add(f"| {s.label} | drift /10⁵ steps | " + " | ".join(
                _e((_get(res, "drift", s.key, dt) or {}).get("drift_per_1e5"), "+.1e")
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

    if comp["runs"]:
        add("## The drum: the paper's statistics and the energy ledger\n")
        add(f"The paper's drum (800 grains, D = 8 cm, Ω = 10 rad/s, disc masses) settled and spun "
            f"up once ({plan['prep_settle']:g} s + {plan['prep_spin']:g} s at the default "
            f"scheme), then carried to every scheme and dt (`carry_state`: the Nordsieck "
            f"values rescaled by (dt'/dt)^k) and run for {plan['drum_frames']} frames × "
            f"{plan['frame_time']:g} s = {plan['drum_frames'] * plan['frame_time']:.2f} s ("
            f"{plan['drum_frames'] * plan['frame_time'] * 10.0 / (2 * math.pi):.3g} revolutions"
            f"), analysed with `tmill.analysis.RunStatistics` exactly as `tmill "
            f"analyze` does. The granular flow is chaotic: runs at different dt decorrelate "
            f"within milliseconds, so they can only agree statistically. The run-to-run spread σ "
            f"comes from {comp['n_seeds']} realisations at the default scheme and dt that differ "
            f"only by a velocity perturbation of 10⁻⁴ cm/s (seeds); the reference is the mean of "
            f"{comp['n_ref']} run(s) at dt = {plan['ref_dt']:g} s (S = "
            f"{tc / plan['ref_dt']:.0f}).\n")
        add("| statistic | reference | σ (one run) | " + " | ".join(
            f"{label[r['scheme']]} {r['dt']:.2g}" for r in comp["runs"]) + " |")
        add("|---|---|---|" + "---|" * len(comp["runs"]))
        for key, lab, unit in DRUM_STATS:
            st = comp["stats"][key]
            fmt = ".4g"
            add(f"| {lab} {('(' + unit + ')') if unit else ''} | {_e(st['ref_mean'], fmt)} | "
                f"{_e(st['sigma'], '.2g')} | " + " | ".join(
                    f"{_e(r['value'][key], fmt)} ({_e(r['z'][key], '+.1f')}σ)"
                    for r in comp["runs"]) + " |")
        add("")
        add("Energy ledger per revolution (erg): W (drum work) = ΔE_kin + ΔE_pot + ΔE_el + "
            "D_normal + D_tangential + residual, for the first revolution of each run; the "
            "residual is divided by the energy turned over, max(W, D) (W ≈ D in steady "
            "rotation), for the worst revolution of the run and for the worst single frame "
            "interval (against the mean per interval).\n")
        add("| run | W | ΔE_kin | ΔE_pot | ΔE_el | D_n | D_t | residual / W | worst frame "
            "residual / mean frame W |")
        add("|---|---|---|---|---|---|---|---|---|")
        for r in res["drum"]["runs"]:
            g = r["ledger"]
            add(f"| {label[r['scheme']]} dt={r['dt']:.2g} seed {r['seed']} | {g['wall_work']:.4g}"
                f" | {g['delta_kinetic']:+.3g} | {g['delta_potential']:+.3g} | "
                f"{g['delta_elastic']:+.3g} | {g['dissipated_normal']:.4g} | "
                f"{g['dissipated_tangential']:.4g} | {_e(g['relative_residual'], '+.1e')} | "
                f"{_e(g['max_frame_residual_rel'])} |")
        add("")
        bad = [r for r in res["drum"]["runs"] if r["ledger"]["relative_residual"] is not None
               and abs(r["ledger"]["relative_residual"]) > LEDGER_TOL]
        gear_bad = sorted({f"{label[r['scheme']]} at {r['dt']:.3g} s" for r in bad
                           if r["scheme"] != "verlet"})
        def residuals(scheme: str, runs: list) -> str:
            """"residual at dt, …" of ``scheme``'s seed-0 runs, largest dt first ("" if none)."""
            pairs = sorted(((r["dt"], r["ledger"]["relative_residual"]) for r in runs
                            if r["scheme"] == scheme and r.get("seed", 0) == 0), reverse=True)
            return ", ".join(f"{_e(v, '+.1e')} at {d:.3g} s" for d, v in pairs)

        verlet = residuals("verlet", res["drum"]["runs"])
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
                "at 10 µs the flow itself changes (the centre-of-mass angle moves by 6–7 σ). "
                "With γ_T = 3000 /s one contact reaches the limit at dt = 18 µs, a grain with "
                "three sticking contacts at ~6 µs; 7 µs is the onset, 5 µs is clear of it.\n")
        gear_ok = residuals(DEFAULT.key, [r for r in res["drum"]["runs"] if r not in bad])
        if gear_ok:
            add("**Gear's ledger residual below the friction limit is second order in dt** ("
                + gear_ok + "), and it "
                "comes from the crossing correction: the correction books its dashpot power "
                "to first order (the impulse-weighted P₀ term), but the work of its elastic "
                "term (Ḟ₀ = −Y v_n over the fraction of the step) is not in any ledger term — "
                "an energy ~Y v_n² dt² per contact start and end, of opposite signs that cancel "
                "only up to the restitution. Without the correction "
                "(`integrator.crossing_correction = false`) the same drum closes to ~5·10⁻⁷ "
                "per revolution, but then the discrete dissipation it books is itself off: e_n "
                "errors are 100× larger.\n")
        if verlet:
            add("**Verlet's ledger residual is first order in dt** ("
                + verlet + "): it "
                "evaluates the dashpot and the friction at the half-step velocity, so what it "
                "books as dissipated differs from the energy it removes by O(dt), the same "
                "first-order error as in its contact time. No instability: its statistics stay "
                "within noise.\n")

    add("## Recommendation\n")
    for tol, r in rec.items():
        cells = []
        for key, v in r["per_scheme"].items():
            if v["dt"] is None:
                cells.append(f"{label[key]}: none in the grid")
            else:
                cells.append(f"{label[key]}: dt ≤ {v['dt']:.3g} s (S = {tc / v['dt']:.0f}, "
                             f"{_e(v['cost'], '.0f')} s per simulated s)")
        best = r["cheapest"]
        add(f"- **contact-level errors ≤ {float(tol):g}**: " + "; ".join(cells)
            + (f" → cheapest: **{label[best]}**." if best else "."))
    drum_rec = recommend_drum(res, comp)
    if drum_rec["rows"]:
        cells = []
        for x in drum_rec["rows"]:
            mark = "✓" if x["ok"] else "✗"
            cells.append(f"{label[x['scheme']]} {x['dt']:.3g} s {mark} (|z| ≤ "
                         f"{_e(x['z_max'], '.1f')}, ledger {_e(x['ledger'], '+.0e')}, contact "
                         f"{_e(x['contact'], '.0e')})")
        b = drum_rec["best"]
        add(f"- **drum: paper statistics within {Z_TOL:g} σ_Δ of the reference, ledger closed to "
            f"{LEDGER_TOL:g} per revolution, contact-level errors ≤ {DRUM_CONTACT_TOL:g}**: "
            + "; ".join(cells) + (f" → cheapest: **{label[b['scheme']]} at dt = {b['dt']:.3g} "
                                  f"s**." if b else "."))
    add("")
    add(recommendation_text(res, comp, rec))
    text = "\n".join(L) + "\n"
    path = out / "accuracy.md"
    path.write_text(text)
    return path


def recommendation_text(res: dict[str, Any], comp: dict[str, Any], rec: dict[str, Any]) -> str:
    """The closing paragraph: what the measurements support for the scene default."""
    tc = res["meta"]["tc"]
    if res["plan"]["quick"]:
        return ("(--quick: no recommendation is drawn from a smoke test; run the full study.)")
    label = {s.key: s.label for s in SCHEMES}
    d = next((r for r in comp["runs"] if r["scheme"] == DEFAULT.key
              and _k(r["dt"]) == _k(DEFAULT_DT)), None)
    e = contact_error(res, DEFAULT.key, DEFAULT_DT)
    c = _cost(res, DEFAULT.key, DEFAULT_DT) or {}
    parts = [
        f"At the scene default ({DEFAULT.label}, dt = {DEFAULT_DT:g} s, S = {tc / DEFAULT_DT:.0f})"
        f" the worst contact-level errors are e_n {_e(e['en'])}, t_c {_e(e['tc'])}, ξ_max "
        f"{_e(e['xi'])}, ε_t {_e(e['et'])}, incline {_e(e['incline'])}, at "
        f"{_e(c.get('us_per_step'), '.0f')} µs/step ({_e(c.get('s_per_sim_s'), '.0f')} s of wall "
        "time per simulated second for 800 grains)"]
    if d:
        parts.append(f"; in the drum every paper statistic is within {d['z_max']:.1f} σ of the "
                     f"reference and the ledger closes to {abs(d['ledger']):.1e} per revolution")
    parts.append(". ")
    r3 = rec.get("0.003", {})
    best = r3.get("cheapest")
    if best:
        v = r3["per_scheme"][best]
        parts.append(f"For 0.3 % at every contact the cheapest choice is {label[best]} at dt = "
                     f"{v['dt']:.3g} s ({_e(v['cost'], '.0f')} s per simulated second). ")
    b = recommend_drum(res, comp)["best"]
    if b and c.get("s_per_sim_s"):
        gain = c["s_per_sim_s"] / b["cost"]
        if (b["scheme"], _k(b["dt"])) == (DEFAULT.key, _k(DEFAULT_DT)):
            parts.append("The cheapest configuration that meets the drum-level target is the "
                         "default itself, so the measurements support keeping it.")
        elif gain < 1.2:
            parts.append(f"The cheapest configuration that meets the drum-level target is "
                         f"{label[b['scheme']]} at dt = {b['dt']:.3g} s; the default costs only "
                         f"{100 * (gain - 1):.0f} % more, so the measurements support keeping "
                         "it.")
        else:
            parts.append(f"The cheapest configuration that meets the drum-level target is "
                         f"{label[b['scheme']]} at dt = {b['dt']:.3g} s, {gain:.1f}× cheaper "
                         "than the default: the measurements support making it the default.")
    return "".join(parts)
