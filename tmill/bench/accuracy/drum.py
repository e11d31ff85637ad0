"""The paper's drum in the study: its preparation, carrying a state across schemes and time
steps, the cost of a step, and one measured revolution with its energy ledger.

The drum is settled and spun up once with the default scheme (cached under ``$TMILL_CACHE`` or
~/.cache/tmill) and its state is carried to every scheme and dt by :func:`carry_state`. cgs
units; energies in erg, times in s.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tmill.bench.accuracy.plan import DEFAULT, DEFAULT_DT, SCHEMES, Plan, Scheme, dt_key
from tmill.bench.accuracy.results import DrumLedger, DrumRun, Ledger, TimedCost
from tmill.scene import Scene, load_scene

if TYPE_CHECKING:  # both import Taichi; the study imports them only when it runs
    from tmill.engine.simulation import Simulation
    from tmill.io.runfile import RunWriter

Log = Callable[[str], None]


def drum_base() -> Path:
    from tmill.paths import scene_path

    return scene_path("mill-omega10.toml")


def drum_scene(plan: Plan, scheme: Scheme, dt: float, frame_steps: int = 1, frames: int = 0,
               prep: bool = False) -> Scene:
    """The paper's drum at Ω = 10 rad/s with this scheme and dt (s); the drum turns from step 0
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


@dataclass(frozen=True)
class Prepared:
    """A drum state: Nordsieck array ``q`` (order, N, 3) scaled with time step ``dt`` (s)."""

    q: np.ndarray
    dt: float
    seconds: float  # wall time spent preparing (0 from the cache)


def prepare_drum(plan: Plan, log: Log) -> Prepared:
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
    sim.run(steps=sc.schedule.settle_steps + sc.schedule.spinup_steps)
    q = sim.checkpoint()["q"]
    sim.close()
    np.savez(cache, q=q, dt=DEFAULT_DT)
    return Prepared(q, DEFAULT_DT, time.perf_counter() - t0)


def _initial_q(sc: Scene) -> np.ndarray:
    """The scene's grains at rest as Gear's Nordsieck array (6, N, 3), scaled with its dt."""
    q = np.zeros((6, sc.n, 3))
    q[0, :, :2] = sc.position
    q[1, :, :2] = sc.velocity * sc.dt
    return q


def carry_state(sim: Simulation, q_src: np.ndarray, dt_src: float, perturb_seed: int = 0,
                perturb_speed: float = 1e-4) -> None:
    """Put the state ``q_src`` (Nordsieck (order, N, 3), scaled with ``dt_src`` s) into ``sim``
    at step 0.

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


# -- cost ------------------------------------------------------------------------------------


@dataclass
class _Timed:
    """One configuration being timed: ``steps`` per segment, segment wall and CPU times (s)."""

    sim: Simulation
    steps: int
    rebuilds0: int
    walls: list[float] = field(default_factory=list)
    cpus: list[float] = field(default_factory=list)


def time_drum_all(plan: Plan, prep: Prepared, log: Log,
                  tick: Callable[[], object] | None = None) -> dict[str, dict[str, TimedCost]]:
    """Cost of the drum at every (scheme, dt) of the plan, keyed by scheme and dt key;
    ``tick()`` after each configuration is warmed and after each timing round (a bar).

    All simulations are built and warmed first, then timed round-robin, one segment each per
    round: other jobs on a shared machine come in bursts, and interleaving spreads a burst over
    all configurations instead of ruining one; the minimum over rounds is what the machine can
    do (contention only ever adds time).
    """
    from tmill.engine.simulation import Simulation

    timed: dict[tuple[str, float], _Timed] = {}
    for s in SCHEMES:
        for dt in plan.dts:
            sim = Simulation(drum_scene(plan, s, dt))
            carry_state(sim, prep.q, prep.dt)
            n = max(3000, int(round(plan.timing_span / dt)))
            sim.run(steps=500)  # warm-up: compiles, touches the caches
            timed[(s.key, dt)] = _Timed(sim, n, sim.rebuilds)
            if tick is not None:
                tick()
        log(f"cost: {s.label} compiled and warmed at {len(plan.dts)} time steps")
    for k in range(plan.timing_repeats):
        for t in timed.values():
            t0, c0 = time.perf_counter(), time.process_time()
            t.sim.run(steps=t.steps)
            t.walls.append(time.perf_counter() - t0)
            t.cpus.append(time.process_time() - c0)
        if tick is not None:
            tick()
        log(f"cost: timing round {k + 1}/{plan.timing_repeats} done")
    out: dict[str, dict[str, TimedCost]] = {}
    for (key, dt), t in timed.items():
        rebuilds = max(t.sim.rebuilds - t.rebuilds0, 1)
        t.sim.close()
        n, w = t.steps, min(t.walls) / t.steps
        out.setdefault(key, {})[dt_key(dt)] = TimedCost(
            us_per_step=1e6 * w, us_per_step_median=1e6 * statistics.median(t.walls) / n,
            cpu_us_per_step=1e6 * min(t.cpus) / n, s_per_sim_s=w / dt, steps=n,
            repeats=plan.timing_repeats, steps_per_rebuild=n * len(t.walls) / rebuilds)
    return out


# -- one measured run ------------------------------------------------------------------------


def _writer(path: Path, sc: Scene) -> RunWriter:
    """A scratch run file for the frames that :class:`RunStatistics` analyses."""
    from tmill import __version__
    from tmill.io.runfile import RunMeta, RunWriter

    return RunWriter(path, RunMeta(scene=sc.config()),
                     {"radius": sc.radius, "mass": sc.mass, "inertia": sc.inertia},
                     quantities=("position", "velocity", "omega", "pressure"), contacts=True,
                     overwrite=True, versions={"tmill": __version__})


def _ledger_row(sim: Simulation) -> list[float]:
    """t (s) and the ledger's cumulative terms (erg): E_kin, E_pot, E_el, W, D_n, D_t."""
    e = sim.energies()
    dn, dtg = sim.dissipated
    return [sim.time, e["kinetic_translational"] + e["kinetic_rotational"], e["potential"],
            e["elastic"], sim.wall_work, dn, dtg]


def _record(sim: Simulation, writer: RunWriter, frames: int,
            frame_steps: int) -> tuple[np.ndarray, list[float], float]:
    """Run ``frames`` frames into ``writer``; returns the ledger rows (frames + 1, 7), the wall
    time of each frame's steps and the total wall time (s)."""
    rows = [_ledger_row(sim)]
    segs = []
    t_all = time.perf_counter()
    for _ in range(frames):
        t0 = time.perf_counter()
        sim.run(steps=frame_steps)
        segs.append(time.perf_counter() - t0)
        frame = sim.frame()
        ke = 0.5 * float(np.sum(frame.mass * np.sum(frame.velocity**2, axis=1)))
        ke += 0.5 * float(np.sum(frame.inertia * frame.omega**2))
        writer.append(frame, {"drum_omega": frame.drum_omega, "wall_torque": frame.wall_torque,
                              "wall_work": sim.wall_work, "kinetic_energy": ke})
        sim.reset_torque_average()
        rows.append(_ledger_row(sim))
    return np.array(rows), segs, time.perf_counter() - t_all


def ledger(led: np.ndarray, a: int, b: int) -> Ledger:
    """Energy ledger between rows a and b of ``led`` (columns: t, E_kin, E_pot, E_el, W, D_n,
    D_t); the residual W − ΔE − D is divided by the energy turned over, max(W, D) (in steady
    rotation W ≈ D; from rest W ≪ ΔE_pot), and the worst single frame interval's residual by
    the mean per interval."""
    work = led[b, 4] - led[a, 4]
    d_e = (led[b, 1:4] - led[a, 1:4]).sum()
    diss = (led[b, 5] - led[a, 5]) + (led[b, 6] - led[a, 6])
    seg = led[a:b + 1]
    per = np.diff(seg[:, 4]) - np.diff(seg[:, 1:4].sum(axis=1)) - np.diff(seg[:, 5] + seg[:, 6])
    scale = max(abs(work), diss)
    return Ledger(t0=float(led[a, 0]), t1=float(led[b, 0]), wall_work=float(work),
                  delta_kinetic=float(led[b, 1] - led[a, 1]),
                  delta_potential=float(led[b, 2] - led[a, 2]),
                  delta_elastic=float(led[b, 3] - led[a, 3]),
                  dissipated_normal=float(led[b, 5] - led[a, 5]),
                  dissipated_tangential=float(led[b, 6] - led[a, 6]),
                  residual=float(work - d_e - diss),
                  relative_residual=float((work - d_e - diss) / scale) if scale else None,
                  max_frame_residual_rel=float(np.abs(per).max() / (scale / len(per)))
                  if scale and len(per) else None)


def drum_ledger(led: np.ndarray, frames: int, per_rev: int) -> DrumLedger:
    """The ledger per revolution of ``per_rev`` frames (all frames if fewer): the first
    revolution's terms with the worst revolution's relative residuals."""
    cuts = list(range(0, frames + 1, per_rev))
    if cuts[-1] != frames and len(cuts) == 1:
        cuts.append(frames)
    revs = [ledger(led, a, b) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    worst = max(revs, key=lambda g: abs(g.relative_residual or 0.0))
    first = {**asdict(revs[0]), "relative_residual": worst.relative_residual,
             "max_frame_residual_rel": max(g.max_frame_residual_rel or 0.0 for g in revs)}
    return DrumLedger(**first, revolutions=tuple(revs))


def drum_run(plan: Plan, scheme: Scheme, dt: float, prep: Prepared, seed: int,
             workdir: Path, sim: Simulation | None = None) -> DrumRun:
    """One revolution (``drum_frames`` × ``frame_time``) of the drum from the prepared state,
    frames recorded to a scratch run file in ``workdir`` and analysed with
    :class:`RunStatistics`; the energy ledger tracked (``track_dissipation=True``); guards on.
    ``sim``: a simulation of the same scene to reuse (saves a compile); it is left open, else a
    new one is made and closed."""
    from tmill.analysis.statistics import RunStatistics
    from tmill.engine.guards import guard_operations
    from tmill.engine.simulation import Simulation

    frame_steps = max(1, int(round(plan.frame_time / dt)))
    sc = drum_scene(plan, scheme, dt, frame_steps, plan.drum_frames)
    own = sim is None
    if own:
        sim = Simulation(sc, track_dissipation=True)
    carry_state(sim, prep.q, prep.dt, perturb_seed=seed)
    sim.operations = guard_operations(sim)
    path = workdir / f"drum-{scheme.key}-{dt_key(dt)}-{seed}.h5"
    writer = _writer(path, sc)
    led, segs, wall = _record(sim, writer, plan.drum_frames, frame_steps)
    writer.close("complete")
    if own:
        sim.close()
    summ = RunStatistics().compute(path).summary()
    path.unlink(missing_ok=True)
    # Frames per turn rounded: 63 × 0.01 s = 1.003 turns at 10 rad/s.
    per_rev = max(1, int(round(2 * math.pi / sc.drum_omega / (frame_steps * dt))))
    frac = summ["pressure_fraction_above"]
    return DrumRun(
        scheme=scheme.key, dt=dt, seed=seed, steps=frame_steps * plan.drum_frames,
        sim_time=frame_steps * plan.drum_frames * dt, wall_s=wall,
        us_per_step_run=1e6 * statistics.median(segs) / frame_steps,
        pressure_mean=summ["pressure_mean"], frac1000=frac.get("1000"),
        frac3000=frac.get("3000"), L0=summ["chain_length_decay"]["L0"],
        L0_err=summ["chain_length_decay"]["L0_err"], com_angle_deg=summ["com_angle_deg"],
        kinetic_energy_mean=summ["kinetic_energy_mean"], power_draw=summ["power_draw"],
        chains_per_frame=summ["chains_per_frame"],
        ledger=drum_ledger(led, plan.drum_frames, per_rev),
    )
