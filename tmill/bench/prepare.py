"""A fast preparation of the bench drum's rotating state: the bed built at its packing density.

The full preparation (:func:`tmill.bench.speed.prepared` with ``prep="full"``) drops the grains
from a drum-wide random insertion, lets them settle with the drum at rest and spins the drum up
for the same number of turns at every size: ~√D/dt steps, most of an hour at N = 10⁵. This one
skips the fall and the spin-up:

1. **A dense patch.** ``PATCH_N`` grains (the scene's radius range) settle under gravity in a
   box of ``PATCH_WIDTH`` cm with three walls (a few seconds; cached). Its lower part, below
   ``PATCH_CUT`` of its height, is a random packing at the bed's density (~0.8 covered).
2. **The bed.** The patch is tiled over the drum; of the sites inside the drum those lowest
   along a surface normal tilted by the steady state's centre-of-mass angle (``tilt_deg``,
   positive towards +x, CCW drum) take the N grains: the bed starts with its steady surface
   slope. The scene's own radii (the same generator draws as its random insertion) are matched
   to the sites by rank, so a grain sits where the patch had one of nearly its size (mismatch
   ~10⁻³ cm, overlaps of a few % of the smallest radius at worst). Every grain starts in
   solid-body rotation with the drum (v = Ω × r, spin Ω).
3. **Settle with larger damping** (``DAMP_FACTOR`` × γ_N, drum turning) for ``DAMP_TAU`` × τ,
   τ = √(D/g): the seams between tiles close, the mismatch overlaps and the bed's compression
   under its own weight are damped out.
4. **Release**: the scene's own law for ``RELEASE_TAU`` × τ, in which the flowing layer forms.

:func:`quick_state` returns the checkpoint of the released state; what it is checked against
(centre-of-mass angle and wall torque against the full preparation at N = 800 and 12 800) is in
the README's Performance section and ``benchmarks/prep_check.py``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np

#: Grains and width (cm) of the dense patch, and the fraction of its settled height kept.
PATCH_N, PATCH_WIDTH, PATCH_CUT = 3000, 12.0, 0.85
#: γ_N multiplier of the damped settle, and the two phases' durations in units of √(D/g).
DAMP_FACTOR, DAMP_TAU, RELEASE_TAU = 5.0, 0.15, 3.0
#: Bumped whenever the construction changes (part of the cache key).
PREP_VERSION = 1


def tau(diameter: float, g: float = 981.0) -> float:
    """√(D/g) (s): the drum's free-fall time scale."""
    return math.sqrt(diameter / g)


def com_angle_deg(position: np.ndarray, mass: np.ndarray) -> float:
    """The charge's centre-of-mass angle atan2(x_cm, −y_cm) (degrees, towards +x; 0 straight
    below the axis) of grains at ``position`` ((N, 2) cm, or (N, 3) with φ last; drum axis at the
    origin) with ``mass`` ((N,) g): the bed's tilt that the quick preparation starts from and the
    checks compare."""
    m = np.asarray(mass, dtype=np.float64)
    xc, yc = (m @ np.asarray(position, dtype=np.float64)[:, :2]) / m.sum()
    return math.degrees(math.atan2(float(xc), -float(yc)))


def scene_radii(scene) -> np.ndarray:
    """The radii a random insertion of ``scene``'s grains draws (the generator's first draws)."""
    g = scene.grains
    rng = np.random.default_rng(g.seed)
    rmin, rmax = g.radius
    return rng.uniform(rmin, rmax, size=g.count) if rmax > rmin else np.full(g.count, rmin)


def dense_patch(scene, cache: Path | None = None, threads: int | None = None,
                log=None) -> tuple[np.ndarray, np.ndarray, float]:
    """(positions (M, 2) cm, radii (M,), period height cm) of the settled patch, x in
    [0, PATCH_WIDTH], y in [0, period); cached in ``cache`` (a directory) when given."""
    from tmill.engine.simulation import Simulation
    from tmill.scene import load_scene

    rmin, rmax = scene.grains.radius
    key = (f"patch-{PATCH_N}-{PATCH_WIDTH:g}-{rmin:g}-{rmax:g}-{scene.grains.density:g}"
           f"-v{PREP_VERSION}")
    path = cache / f"{key}.npz" if cache is not None else None
    if path is not None and path.exists():
        with np.load(path) as z:
            return z["position"], z["radius"], float(z["period"])
    c = scene.contact
    area = PATCH_N * math.pi * (rmax**3 - rmin**3) / (3 * (rmax - rmin)) if rmax > rmin \
        else PATCH_N * math.pi * rmin**2
    height = area / (0.40 * PATCH_WIDTH)  # inserted at 40 % coverage
    w = PATCH_WIDTH
    box = load_scene({
        "name": "bench-patch",
        "grains": {"count": PATCH_N, "radius": [rmin, rmax], "seed": 7,
                   "density": scene.grains.density, "mass_model": scene.grains.mass_model,
                   "region": [0.0, 0.0, w, height]},
        "contact": {"stiffness": c.stiffness, "gamma_n": c.gamma_n, "gamma_t": c.gamma_t,
                    "mu": c.mu},
        "walls": [{"point": [0.0, 0.0], "normal": [0.0, 1.0]},
                  {"point": [0.0, 0.0], "normal": [1.0, 0.0]},
                  {"point": [w, 0.0], "normal": [-1.0, 0.0]}],
        "gravity": {"g": scene.gravity.g},
        "integrator": {"dt": scene.dt},
        "run": {"settle_time": 0.0, "spinup_time": 0.0, "measure_time": 0.0},
    })
    if log:
        log(f"  dense patch: {PATCH_N} grains settling in a {w:g} cm box ...")
    sim = Simulation(box, threads=threads)
    sim.steps_per_call = 5000
    fall = math.sqrt(2 * height / scene.gravity.g)
    sim.run(time=2.0 * fall + 0.1)
    x, _ = sim.kinematics()
    sim.close()
    pos, rad = x[:, :2], box.radius
    settled = area / (0.82 * w)  # the packing's height at its random-packing density
    period = PATCH_CUT * settled
    keep = pos[:, 1] + rad <= period
    pos, rad = pos[keep], rad[keep]
    if path is not None:
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, position=pos, radius=rad, period=period)
        tmp.replace(path)
    return pos, rad, period


def bed_positions(radius: np.ndarray, drum_radius: float, tilt_deg: float,
                  patch: tuple[np.ndarray, np.ndarray, float],
                  rng: np.random.Generator) -> np.ndarray:
    """(N, 2) centres (cm) of the N grains of ``radius`` in a bed at the patch's density,
    inside the drum and filled from the bottom along a surface tilted by ``tilt_deg``."""
    ppos, prad, period = patch
    w = PATCH_WIDTH
    n = len(radius)
    off = rng.uniform(0.0, 1.0, 2) * (w, period)
    nx, ny = int(math.ceil(2 * drum_radius / w)) + 1, int(math.ceil(2 * drum_radius / period)) + 1
    ii, jj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    shift = np.stack([ii.ravel() * w, jj.ravel() * period], axis=1) - drum_radius - off
    sites = (ppos[None, :, :] + shift[:, None, :]).reshape(-1, 2)
    srad = np.broadcast_to(prad, (len(shift), len(prad))).reshape(-1)
    gap = 1e-3 * float(radius.min())
    margin = max(0.0, float(radius.max() - prad.max()))
    inside = np.hypot(sites[:, 0], sites[:, 1]) + srad + margin + gap <= drum_radius
    sites, srad = sites[inside], srad[inside]
    if len(sites) < n:
        raise ValueError(f"the drum holds only {len(sites)} patch sites for {n} grains")
    b = math.radians(tilt_deg)
    height = sites @ np.array([-math.sin(b), math.cos(b)])  # along the surface normal
    take = np.argsort(height, kind="stable")[:n]
    sites, srad = sites[take], srad[take]
    pos = np.empty((n, 2))
    pos[np.argsort(radius, kind="stable")] = sites[np.argsort(srad, kind="stable")]
    return pos


def quick_scene(scene, tilt_deg: float, patch, seed: int = 0, damp_tau: float = DAMP_TAU,
                release_tau: float = RELEASE_TAU):
    """``scene`` (the bench drum) with its grains in the tilted bed, rotating with the drum, and
    a schedule that turns the drum from step 0 (``run.settle_time`` = 0) for the release
    (``run.spinup_time`` = ``release_tau`` × τ). The description names the whole recipe, so that
    the scene digest (the cache key) covers the damped phase too."""
    from tmill.scene.insertion import masses

    rad = scene_radii(scene)
    pos = bed_positions(rad, scene.mill.radius, tilt_deg, patch, np.random.default_rng(seed))
    om = scene.mill.omega
    m, inertia = masses(rad, scene.grains.density, scene.grains.mass_model)
    t = tau(scene.mill.diameter, scene.gravity.g)
    # Built by replacing the arrays (load_scene would copy, validate and freeze 10⁶ explicit
    # positions for minutes): the grains section keeps the random insertion's count, radius
    # range and seed, whose radii these are; the positions and velocities, hashed by the scene
    # digest, and the description say what the bed is.
    return dataclasses.replace(
        scene, grains=dataclasses.replace(scene.grains, count=len(rad)),
        description=(f"tmill bench quick bed v{PREP_VERSION}: tilt {tilt_deg:g}°, damped "
                     f"{damp_tau:g} τ at γ_N × {DAMP_FACTOR:g}, released {release_tau:g} τ"),
        run=dataclasses.replace(scene.run, settle_time=0.0, spinup_time=release_tau * t,
                                measure_time=0.0),
        position=pos, velocity=om * np.stack([-pos[:, 1], pos[:, 0]], axis=1),
        spin=np.full(len(rad), om), radius=rad, mass=m, inertia=inertia,
        species_id=np.zeros(len(rad), dtype=np.int32))


def quick_state(scene, threads: int | None = None, arch: str = "cpu", log=None,
                damp_tau: float = DAMP_TAU):
    """(Simulation of ``scene`` at the released state, seconds): steps 3 and 4 above.
    ``scene``: a :func:`quick_scene` (made with the same ``damp_tau``)."""
    from tmill.engine.simulation import Simulation, scene_digest

    t0 = time.perf_counter()
    t = tau(scene.mill.diameter, scene.gravity.g)
    damped = dataclasses.replace(
        scene, contact=dataclasses.replace(scene.contact,
                                           gamma_n=DAMP_FACTOR * scene.contact.gamma_n),
        run=dataclasses.replace(scene.run, spinup_time=damp_tau * t))
    sim = Simulation(damped, arch=arch, threads=threads)
    sim.steps_per_call = 5000
    steps = damped.schedule.measure_start
    if log:
        log(f"  damped settle: {steps} steps (γ_N × {DAMP_FACTOR:g}), drum turning ...")
    sim.run(steps=steps)
    ckpt = sim.checkpoint()
    sim.close()
    sim = Simulation(scene, arch=arch, threads=threads)
    sim.restore({**ckpt, "digest": scene_digest(scene), "step": 0})
    sim.steps_per_call = 5000
    if log:
        log(f"  release: {scene.schedule.measure_start} steps ...")
    sim.run(steps=scene.schedule.measure_start)
    return sim, time.perf_counter() - t0
