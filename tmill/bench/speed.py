"""``tmill bench``: cost of the steady rotating drum, compile and preparation excluded.

The paper's drum (Ω = 10 rad/s, dt = 5 µs, disc masses) at N grains; for N ≠ 800 the drum is
scaled to the same fill (D ∝ √N), either at the paper's Ω (``scaling="omega"``: the Froude number
Fr = Ω²D/2g grows with D, 0.41 at N = 800, 4.6 at N = 10⁵) or at the paper's Froude number
(``scaling="froude"``: Ω ∝ 1/√D, the same physics at every size). Each size is prepared once and
the prepared state is cached, so repeated benchmarks measure only the steady state; the sizes'
timed repeats are interleaved (:func:`run_benches`). Preparation
``"full"``: settle from a drum-wide random insertion, then spin up (half a turn at the paper's
Ω); ``"quick"``: the bed built at its packing density and released (:mod:`tmill.bench.prepare`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import statistics
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tmill.scene import Scene, load_scene

#: How the drum is scaled with N: at the paper's Ω, or at its Froude number.
SCALINGS = ("omega", "froude")
#: How the rotating state is prepared; "auto": full up to :data:`QUICK_FROM` grains, else quick.
PREPS = ("auto", "full", "quick")
QUICK_FROM = 12_800
#: The scene keys :func:`bench_scene` sets from the size: not the user's to override.
SIZING_KEYS = ("grains.count", "mill.diameter", "mill.omega", "run.settle_time",
               "run.spinup_time", "run.measure_time")
#: The paper drum's diameter (cm), grain count and surface tilt of the quick preparation's bed:
#: the full preparation's centre-of-mass angle at N = 800 (degrees, towards +x).
D0, N0, TILT_DEG = 8.0, 800, 31.0


@dataclass
class BenchResult:
    n: int
    diameter: float
    scaling: str  # "omega" (the paper's Ω at every size) or "froude" (Ω ∝ 1/√D)
    omega: float  # rad/s
    froude: float  # Ω²D/2g
    prep: str  # "full" or "quick"; for "quick", the description of the recipe follows
    prep_recipe: str
    us_per_step: float  # median over repeats
    us_per_step_min: float
    cpu_us_per_step: float  # median process CPU time: robust to other jobs on a shared machine
    particle_steps_per_s: float
    repeats: int
    steps: int
    rebuild_interval: float  # steps per Verlet-list rebuild during the measurement
    contacts_per_grain: float  # touching pairs (grain–grain and grain–wall) per grain, at the end
    prep_seconds: float  # 0 when the prepared state came from the cache
    ns_per_particle_step: float  # median wall time / (N × steps)
    field_mb: float  # Taichi fields of the simulation (MB = 10⁶ bytes)
    peak_rss_mb: float  # peak resident memory once this size was warmed up (earlier sizes alive)
    vs_first: float  # ns/particle-step over the first size's, median of interleaved rounds
    overrides: dict[str, Any] = dataclasses.field(default_factory=dict)  # scene keys set


#: Bumped whenever the checkpoint layout changes (2: ``x_prev`` for the crossing correction;
#: 3: ``slots`` for the spatial sort).
CACHE_VERSION = 3


def drum_size(n: int, scaling: str = "omega", omega0: float = 10.0) -> tuple[float, float]:
    """(D cm, Ω rad/s) of the N-grain bench drum: D = 8 √(N/800) (the paper's fill); Ω = Ω₀
    (``scaling="omega"``) or Ω₀ √(8/D) (``"froude"``: Ω² D, hence Fr = Ω²D/2g, constant)."""
    if scaling not in SCALINGS:
        raise ValueError(f"scaling: expected one of {SCALINGS}, got {scaling!r}")
    d = D0 * (n / N0) ** 0.5
    return d, omega0 if scaling == "omega" else omega0 * (D0 / d) ** 0.5


def froude(scene: Scene) -> float:
    """Fr = Ω²D/2g of a drum scene."""
    return scene.mill.omega ** 2 * scene.mill.diameter / (2.0 * scene.gravity.g)


def bench_scene(n: int, base: str | Path | None = None,
                overrides: dict[str, Any] | None = None, scaling: str = "omega") -> Scene:
    """The bench drum at N grains, scaled at constant Ω or constant Froude number
    (:func:`drum_size`); ``overrides`` (scene keys, e.g. ``contact.model``) apply on top of the
    sizing. At constant Froude number the spin-up lasts the same number of turns as at N = 800
    (0.3 s × Ω₀/Ω); at constant Ω it is 0.3 s at every size."""
    from tmill.paths import scene_path

    base = base or scene_path("mill-omega10.toml")
    probe = load_scene(base)
    omega0 = float(probe.mill.omega) if scaling == "froude" else 0.0
    d, omega = drum_size(n, scaling, omega0 or 10.0)
    spinup = 0.3 if scaling == "omega" else 0.3 * omega0 / omega
    # Settling from a drum-wide random insertion takes ~√(2D/g); spin up for a quarter turn.
    settle = max(0.3, 1.5 * (2 * d / 981.0) ** 0.5)
    # Grains falling across a large drum reach √(2gD) (420 cm/s at N = 10⁵); two of the smallest
    # meeting head-on overlap by √2·v/ω₀ (m_eff = m/2), a real 0.6 of the radius there, not a
    # blow-up, so the guard is set to twice that (the default 0.5 from D ≈ 16 cm down).
    rmin = float(probe.radius.min())
    w0 = (float(probe.contact.stiffness) / float(probe.mass.min())) ** 0.5  # ω₀ (1/s)
    guard = min(2.0, max(0.5, 2.0 * (4 * 981.0 * d) ** 0.5 / (w0 * rmin)))
    sizing = {"grains.count": n, "mill.diameter": d, "run.settle_time": settle,
              "run.spinup_time": spinup, "run.measure_time": 0.0, "engine.guard_overlap": guard}
    if scaling == "froude":
        sizing["mill.omega"] = omega
    return load_scene(base, overrides={**sizing, **(overrides or {})})


def _cache_dir() -> Path:
    root = os.environ.get("TMILL_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "tmill")
    p = Path(root) / "bench"
    p.mkdir(parents=True, exist_ok=True)
    return p


def resolve_prep(n: int, prep: str = "auto") -> str:
    """"full" or "quick" for ``prep`` ("auto": quick above :data:`QUICK_FROM` grains)."""
    if prep not in PREPS:
        raise ValueError(f"prep: expected one of {PREPS}, got {prep!r}")
    return prep if prep != "auto" else ("quick" if n > QUICK_FROM else "full")


def prep_scene(n: int, scaling: str = "omega", prep: str = "auto",
               overrides: dict[str, Any] | None = None, log=None, threads: int | None = None,
               quick_tau: tuple[float, float] | None = None):
    """(scene, "full" | "quick"): the scene a preparation runs. For "quick" it is the bench
    drum with its grains in the dense tilted bed (:func:`tmill.bench.prepare.quick_scene`): the
    same drum, law, radii and Ω; only the initial positions and velocities differ.
    ``quick_tau``: (damped, released) durations in √(D/g) (default
    :data:`~tmill.bench.prepare.DAMP_TAU`, :data:`~tmill.bench.prepare.RELEASE_TAU`)."""
    from tmill.bench import prepare

    prep = resolve_prep(n, prep)
    if prep == "full":
        return bench_scene(n, overrides=overrides, scaling=scaling), prep
    # The quick scene needs only the sizing and the radii: skip the random insertion, which
    # takes minutes at N = 10⁶, by loading the drum at N = 2 and changing the count.
    small = bench_scene(n, overrides={"grains.count": 2, **(overrides or {})}, scaling=scaling)
    small = dataclasses.replace(small, grains=dataclasses.replace(small.grains, count=n))
    patch = prepare.dense_patch(small, cache=_cache_dir(), threads=threads, log=log)
    damp, release = quick_tau or (prepare.DAMP_TAU, prepare.RELEASE_TAU)
    return prepare.quick_scene(small, TILT_DEG, patch, damp_tau=damp, release_tau=release), prep


def prepared(n: int, arch: str = "cpu", threads: int | None = None, use_cache: bool = True,
             log=None, overrides: dict[str, Any] | None = None, scaling: str = "omega",
             prep: str = "auto", quick_tau: tuple[float, float] | None = None):
    """``(Simulation, prep_seconds)``: the N-grain bench drum at its steady rotating state.

    The state is prepared once (``prep``, see :func:`prep_scene`; ``log(msg)`` is told first)
    and cached under ``$TMILL_CACHE/bench`` (default ``~/.cache/tmill``) by scene digest and
    :data:`CACHE_VERSION`; ``prep_seconds`` is 0 when it came from the cache. ``overrides``:
    see :func:`bench_scene` (the digest, hence the cache entry, covers them). The simulation's
    ``scene`` is the scene that was prepared (for "quick" its initial grains are the bed's).
    """
    from tmill.bench import prepare
    from tmill.engine.simulation import Simulation, scene_digest

    scene, how = prep_scene(n, scaling, prep, overrides, log, threads, quick_tau)
    tag = "" if how == "full" else f"-quick{prepare.PREP_VERSION}"
    cache = _cache_dir() / f"n{n}-{scene_digest(scene)}{tag}-v{CACHE_VERSION}.npz"
    if use_cache and cache.exists():
        sim = Simulation(scene, arch=arch, threads=threads)
        with np.load(cache) as z:
            sim.restore({k: z[k] for k in z.files})
        return sim, 0.0
    if log:
        log(f"N = {n}: preparing the rotating state ({how}; cached) ...")
    t0 = time.perf_counter()
    if how == "full":
        sim = Simulation(scene, arch=arch, threads=threads)
        sim.steps_per_call = 5000
        sim.run(steps=scene.schedule.measure_start)
    else:
        damp = (quick_tau or (prepare.DAMP_TAU,))[0]
        sim, _ = prepare.quick_state(scene, threads=threads, arch=arch, log=log, damp_tau=damp)
    prep_s = time.perf_counter() - t0
    if use_cache:
        tmp = cache.with_suffix(".tmp.npz")
        np.savez(tmp, **sim.checkpoint())
        tmp.replace(cache)  # a killed preparation leaves no half-written cache
    return sim, prep_s


def run_benches(sizes: list[int], steps: int = 2000, repeats: int = 5, arch: str = "cpu",
                threads: int | None = None, use_cache: bool = True, scaling: str = "omega",
                prep: str = "auto", log=None, quick_tau: tuple[float, float] | None = None,
                overrides: dict[str, Any] | None = None) -> list[BenchResult]:
    """Time the bench drum at each of ``sizes`` grains, interleaved: every size is prepared and
    warmed up first (all stay alive), then each of ``repeats`` rounds times ``steps`` steps of
    every size (:func:`interleaved`, :func:`_repeat`). A shared machine's slow spells then fall
    on every size alike, and each result's ``vs_first`` — the median over rounds of its cost
    per particle-step over the first size's in the same round — compares sizes fairly.
    ``overrides``: scene keys for every size (:func:`bench_scene`)."""
    sims, prep_times, rss = [], [], []
    try:
        for n in sizes:
            if log:
                log(f"N = {n}: preparing (cached after the first time) and warming up ...")
            sim, prep_s = prepared(n, arch, threads, use_cache, log=log, overrides=overrides,
                                   scaling=scaling, prep=prep, quick_tau=quick_tau)
            sims.append(sim)
            sim.steps_per_call = steps
            sim.run(steps=steps)  # warm-up: compiles nothing new, touches the caches
            prep_times.append(prep_s)
            rss.append(_peak_rss_mb())
        builds: list[list[int]] = [[] for _ in sims]
        timings = interleaved([_repeat(sim, steps, b) for sim, b in zip(sims, builds,
                                                                         strict=True)], repeats)
        ratios = relative_cost(timings, sizes)
        return [_result(sims[k], n, steps, timings[k], sum(builds[k]), prep_times[k], rss[k],
                        ratios[k], scaling, prep, overrides)
                for k, n in enumerate(sizes)]
    finally:
        for sim in sims:
            sim.close()


def interleaved(runs: list, repeats: int) -> list[list[tuple[float, float]]]:
    """``repeats`` rounds of ``runs`` (callables returning (wall s, CPU s) of one repeat), each
    round every run once, forwards in even rounds and backwards in odd ones (no run always
    follows the same one); per run its (wall, CPU) of every round, in round order."""
    out: list[list[tuple[float, float]]] = [[] for _ in runs]
    for r in range(repeats):
        order = range(len(runs)) if r % 2 == 0 else range(len(runs) - 1, -1, -1)
        for k in order:
            out[k].append(runs[k]())
    return out


def relative_cost(timings: list[list[tuple[float, float]]], sizes: list[int]) -> list[float]:
    """Per size, the median over rounds of (wall time / N) over the first size's (wall time /
    N) in the same round: the cost per particle-step relative to the first size."""
    first = [t / sizes[0] for t, _ in timings[0]]
    return [statistics.median(t / n / f for (t, _), f in zip(ts, first, strict=True))
            for ts, n in zip(timings, sizes, strict=True)]


def _repeat(sim, steps: int, builds: list[int]):
    """One timed repeat of ``sim`` (its list builds appended to ``builds``), after an untimed
    tenth as many steps: the other sizes' rounds have evicted its working set, and a small drum
    timed cold would pay for reloading it (~5 % at N = 800 after N = 10⁵)."""
    def run() -> tuple[float, float]:
        sim.run(steps=max(1, steps // 10))
        r0 = sim.rebuilds
        t, c = time.perf_counter(), time.process_time()
        sim.run(steps=steps)
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        builds.append(sim.rebuilds - r0)
        return wall, cpu

    return run


def _result(sim, n: int, steps: int, timing: list[tuple[float, float]], rebuilds: int,
            prep_s: float, peak_rss: float, vs_first: float, scaling: str, prep: str,
            overrides: dict[str, Any] | None) -> BenchResult:
    scene = sim.scene
    times = [t for t, _ in timing]
    med = statistics.median(times)
    # The work per grain depends on the state as much as on N: the number of contacts per grain
    # and the rebuild interval say how hard a state is (README, Performance).
    contacts = len(sim.contacts()) / n
    how = resolve_prep(n, prep)
    return BenchResult(
        n=n, diameter=scene.mill.diameter, scaling=scaling, omega=float(scene.mill.omega),
        froude=froude(scene), prep=how,
        prep_recipe=scene.description if how == "quick" else
        "settle from a drum-wide random insertion, then spin up",
        us_per_step=1e6 * med / steps,
        us_per_step_min=1e6 * min(times) / steps,
        cpu_us_per_step=1e6 * statistics.median(c for _, c in timing) / steps,
        particle_steps_per_s=n * steps / med,
        repeats=len(timing), steps=steps,
        rebuild_interval=steps * len(timing) / max(rebuilds, 1),
        contacts_per_grain=contacts,
        prep_seconds=prep_s, ns_per_particle_step=1e9 * med / (n * steps),
        field_mb=sim.memory_bytes() / 1e6, peak_rss_mb=peak_rss, vs_first=vs_first,
        overrides=dict(overrides or {}),
    )


def _peak_rss_mb() -> float:
    try:
        import resource
    except ImportError:  # not on Windows
        return float("nan")
    kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux, bytes on macOS
    return kib * (1.0 if sys.platform == "darwin" else 1024.0) / 1e6


def format_table(results: list[BenchResult]) -> str:
    """The results as a text table; "× first" is :attr:`BenchResult.vs_first`."""
    lines = ["      N   D (cm)  Ω (rad/s)     Fr   prep   wall µs/step (median, min)   CPU µs/step"
             "   particle-steps/s   ns/particle-step   × first   steps/rebuild   contacts/grain"
             "   fields MB   peak RSS MB",
             "-------  -------  ---------  -----  -----  ---------------------------  ------------"
             "  -----------------  -----------------  --------  --------------  ---------------"
             "  ----------  ------------"]
    for r in results:
        lines.append(f"{r.n:7d}  {r.diameter:7.2f}  {r.omega:9.3f}  {r.froude:5.2f}  {r.prep:>5s}"
                     f"  {r.us_per_step:13.1f} {r.us_per_step_min:13.1f}"
                     f"  {r.cpu_us_per_step:12.1f}  {r.particle_steps_per_s:16.3g}"
                     f"  {r.ns_per_particle_step:17.1f}  {r.vs_first:8.2f}"
                     f"  {r.rebuild_interval:14.1f}  {r.contacts_per_grain:15.2f}"
                     f"  {r.field_mb:10.1f}  {r.peak_rss_mb:12.0f}")
    return "\n".join(lines)


def to_json(results: list[BenchResult]) -> str:
    return json.dumps([asdict(r) for r in results], indent=2)
