"""Grains of a scene: masses, the explicit lists checked, or a seeded random insertion.

Units: cm, g, g cm².
"""

from __future__ import annotations

import math

import numpy as np

from tmill.errors import SceneError
from tmill.scene.lifters import inner_radius, lifter_outlines, signed_distance
from tmill.scene.liner import distance_to, liner_outline
from tmill.scene.liner import inner_radius as liner_inner_radius
from tmill.scene.model import GrainsSection, MillSection, SceneConfig
from tmill.scene.timescales import check_dt, check_scene_dt

#: The least grain mass (g): far below any physical grain, far above float underflow.
MIN_MASS = 1e-100


def masses(radius: np.ndarray, density: float, model: str,
           key: str = "grains.density") -> tuple[np.ndarray, np.ndarray]:
    """Mass (g) and moment of inertia (g cm²) of each grain for the given mass model; a
    density whose masses are not finite or below :data:`MIN_MASS` (their products, e.g. the
    effective mass, would underflow) is refused in one line naming ``key``."""
    if model == "disc":
        m, shape = density * np.pi * radius**2, 0.5
    else:
        m, shape = density * 4.0 / 3.0 * np.pi * radius**3, 0.4
    if not (np.all(m > MIN_MASS) and np.all(np.isfinite(m))):
        raise SceneError(key, f"{density:g} g/cm³ gives grains of vanishing or infinite mass; "
                         "use a density of order 1 (2.5 for the paper's grains)")
    return m, shape * m * radius**2


def make_grains(config: SceneConfig, where: str | None) -> dict[str, np.ndarray]:
    """The grain arrays of a scene (see :class:`~tmill.scene.model.Scene`): explicit lists or a
    seeded random insertion. One-line SceneErrors for inconsistent or impossible input."""
    if config.species:
        return _species_grains(config, where)
    g = config.grains
    explicit = g.positions is not None or g.radii is not None
    random = g.count is not None or g.radius is not None
    if explicit and random:
        raise SceneError("grains", "give either count+radius (random) or positions+radii", where)
    if not explicit and not random:
        raise SceneError(
            "grains", "no grains: give count and radius, or positions and radii", where
        )
    if explicit:
        pos, vel, spin, rad = _explicit(g, config.mill, where)
    else:
        pos, vel, spin, rad = _random(config, where)
    m, inertia = masses(rad, g.density, g.mass_model)
    return {"position": pos, "velocity": vel, "spin": spin, "radius": rad, "mass": m,
            "inertia": inertia, "species_id": np.zeros(len(rad), dtype=np.int32)}


def _species_grains(config: SceneConfig, where: str | None) -> dict[str, np.ndarray]:
    """The grains of a scene with ``[[species]]``, at rest: the radii of each species in table
    order from one generator seeded with ``grains.seed``, then all of them inserted together
    (largest first, so the balls of a ball–ore scene go in before the ore fills the gaps)."""
    rng = np.random.default_rng(config.grains.seed)
    radii, ids = [], []
    for k, sp in enumerate(config.species):
        rmin, rmax = sp.radius
        radii.append(rng.uniform(rmin, rmax, size=sp.count) if rmax > rmin
                     else np.full(sp.count, rmin))
        ids.append(np.full(sp.count, k, dtype=np.int32))
    rad, sid = np.concatenate(radii), np.concatenate(ids)
    m, inertia = np.zeros(len(rad)), np.zeros(len(rad))
    for k, sp in enumerate(config.species):
        sel = sid == k
        m[sel], inertia[sel] = masses(rad[sel], sp.density, sp.mass_model,
                                      f"species[{k}].density")
    # The time step depends on the radii and masses only: refuse a bad dt before the insertion.
    check_scene_dt(config, m, rad, sid, where)
    pos = insert(rng, rad, config.mill, config.grains.region, where, blame="species")
    n = len(rad)
    return {"position": pos, "velocity": np.zeros((n, 2)), "spin": np.zeros(n), "radius": rad,
            "mass": m, "inertia": inertia, "species_id": sid}


def _explicit(g: GrainsSection, mill: MillSection | None, where: str | None) -> tuple:
    """(position (N, 2), velocity (N, 2), spin (N,), radius (N,)) of explicit grains, checked."""
    if g.positions is None or g.radii is None:
        missing = "positions" if g.positions is None else "radii"
        raise SceneError(f"grains.{missing}", "missing; explicit grains need both", where)
    pos = np.array(g.positions, dtype=np.float64).reshape(-1, 2)
    rad = np.array(g.radii, dtype=np.float64)
    n = len(rad)
    if len(pos) != n:
        raise SceneError("grains.positions", f"has {len(pos)} entries but radii has {n}", where)
    if n == 0:
        raise SceneError("grains.positions", "no grains given", where)
    vel = np.zeros((n, 2))
    if g.velocities is not None:
        vel = np.array(g.velocities, dtype=np.float64).reshape(-1, 2)
        if len(vel) != n:
            raise SceneError("grains.velocities", f"needs {n} entries, has {len(vel)}", where)
    spin = np.zeros(n)
    if g.spins is not None:
        spin = np.array(g.spins, dtype=np.float64)
        if len(spin) != n:
            raise SceneError("grains.spins", f"needs {n} entries, has {len(spin)}", where)
    if mill is not None:
        reach = np.hypot(pos[:, 0], pos[:, 1]) + rad
        bad = np.flatnonzero(reach > mill.radius)
        if bad.size:
            k = int(bad[0])
            raise SceneError(
                f"grains.positions[{k}]",
                f"grain reaches {reach[k]:.4g} cm from the axis, outside the drum "
                f"(radius {mill.radius:g} cm); move it inside",
                where,
            )
    if mill is not None and mill.lifters is not None:
        _clear_of_lifters(pos, rad, mill, where)
    if mill is not None and mill.liner is not None:
        bad = np.flatnonzero(distance_to(pos, liner_outline(mill)) < rad)
        if bad.size:
            raise SceneError(f"grains.positions[{int(bad[0])}]", "grain overlaps the liner or "
                             "lies outside it; move it inside", where)
    if not g.allow_overlap:
        pair = first_overlap(pos, rad)
        if pair is not None:
            a, b = pair
            raise SceneError(
                f"grains.positions[{b}]",
                f"grain {b} overlaps grain {a}; move it or set grains.allow_overlap = true",
                where,
            )
    return pos, vel, spin, rad


def _clear_of_lifters(pos: np.ndarray, rad: np.ndarray, mill: MillSection,
                      where: str | None) -> None:
    """Explicit grains must start clear of the bars (where they are at t = 0)."""
    for k, bar in enumerate(lifter_outlines(mill, 0.0)):
        bad = np.flatnonzero(signed_distance(pos, bar)[0] < rad)
        if bad.size:
            raise SceneError(f"grains.positions[{int(bad[0])}]", f"grain overlaps lifter bar "
                             f"{k} at t = 0; move it clear of the bar", where)


def _random(config: SceneConfig, where: str | None) -> tuple:
    """(position, velocity, spin, radius) of a seeded random insertion (at rest)."""
    g = config.grains
    if g.count is None or g.radius is None:
        missing = "count" if g.count is None else "radius"
        raise SceneError(
            f"grains.{missing}", "missing; random insertion needs count and radius", where
        )
    for k in ("velocities", "spins"):
        if getattr(g, k) is not None:
            raise SceneError(f"grains.{k}", "only for explicit grains (positions + radii)", where)
    rng = np.random.default_rng(g.seed)
    rmin, rmax = g.radius
    rad = rng.uniform(rmin, rmax, size=g.count) if rmax > rmin else np.full(g.count, rmin)
    # The time step depends on the radii only: refuse a bad dt before a long insertion.
    m, _ = masses(rad, g.density, g.mass_model)
    check_dt(config.contact, config.integrator, m, config.has_boundary, where, float(rmin),
             g.mass_model)
    pos = insert(rng, rad, config.mill, g.region, where)
    return pos, np.zeros((len(rad), 2)), np.zeros(len(rad)), rad


def first_overlap(pos: np.ndarray, rad: np.ndarray) -> tuple[int, int] | None:
    """First overlapping pair (a < b) by a cell search, or None. Touching is allowed."""
    from tmill.neighbours_np import pairs_within

    i, j, d = pairs_within(pos, rad, 0.0)
    bad = d < (rad[i] + rad[j]) * (1.0 - 1e-12)
    if not bad.any():
        return None
    k = int(np.flatnonzero(bad)[np.lexsort((i[bad], j[bad]))[0]])
    return int(min(i[k], j[k])), int(max(i[k], j[k]))


#: Candidates drawn per try and tries per grain of the random insertion.
BATCH, TRIES = 64, 200


def insert(
    rng: np.random.Generator,
    rad: np.ndarray,
    mill: MillSection | None,
    region: tuple[float, ...] | None,
    where: str | None,
    blame: str | None = None,
) -> np.ndarray:
    """Seeded random sequential insertion without overlap, largest grains first: (N, 2) cm.

    Inside the drum by default, or inside ``region`` = [xmin, ymin, xmax, ymax]. Candidates are
    drawn in batches and tested against a cell grid, so 10⁵ grains insert in seconds. A failure
    names ``blame`` (default: the key that set the space or the count).
    """
    n = len(rad)
    gap = 1e-3 * float(rad.min())  # a small clearance: inserted grains start out of contact
    key, lo, area, draw = _space(mill, region, gap, where)
    key = blame or key
    fill = float(np.sum(np.pi * rad**2)) / area
    # Random sequential addition of discs jams near a covered fraction of 0.55; stay well below.
    if fill > 0.5:
        raise SceneError(
            key,
            f"cannot insert: the grains would cover {fill:.0%} of the space "
            "(random insertion works up to ~50%); use fewer or smaller grains",
            where,
        )
    cell = 2.0 * float(rad.max()) + gap
    grid: dict[tuple[int, int], list[int]] = {}
    pos = np.zeros((n, 2))
    for idx in np.argsort(-rad, kind="stable"):
        if not _place(int(idx), rng, rad, pos, grid, draw, lo, cell, gap):
            raise SceneError(
                key,
                f"cannot insert grain {int(idx)} of {n} without overlap after "
                f"{TRIES * BATCH} tries; use fewer or smaller grains",
                where,
            )
    return pos


def _space(mill: MillSection | None, region: tuple[float, ...] | None, gap: float,
           where: str | None):
    """(key to blame, grid origin (2,) cm, area cm², ``draw(rng, r)`` → (BATCH, 2) candidate
    centres for a grain of radius r) of the insertion space: the region, else the drum."""
    if region is not None:
        if len(region) != 4 or region[2] <= region[0] or region[3] <= region[1]:
            raise SceneError(
                "grains.region", "expected [xmin, ymin, xmax, ymax] with min < max", where
            )
        x0, y0, x1, y1 = region

        def draw(rng: np.random.Generator, r: float) -> np.ndarray:
            return rng.uniform([x0 + r, y0 + r], [x1 - r, y1 - r], size=(BATCH, 2))

        return "grains.region", np.array([x0, y0]), (x1 - x0) * (y1 - y0), draw
    if mill is None:
        raise SceneError(
            "grains.region",
            "random insertion without a drum needs a region [xmin, ymin, xmax, ymax]",
            where,
        )
    big_r = mill.radius
    bars = lifter_outlines(mill, 0.0) if mill.lifters is not None else ()
    inner = inner_radius(mill) if mill.lifters is not None else big_r
    liner = liner_outline(mill) if mill.liner is not None else None
    if liner is not None:
        inner = min(inner, liner_inner_radius(mill))

    def draw(rng: np.random.Generator, r: float) -> np.ndarray:
        rr = (big_r - r - gap) * np.sqrt(rng.uniform(0.0, 1.0, BATCH))
        th = rng.uniform(0.0, 2 * np.pi, BATCH)
        cand = np.stack([rr * np.cos(th), rr * np.sin(th)], axis=1)
        if len(bars) or liner is not None:  # the drum at rest: as it is at t = 0
            near = rr > inner - r - gap
            clear = np.ones(len(cand), dtype=bool)
            for bar in bars:
                clear[near] &= signed_distance(cand[near], bar)[0] > r + gap
            if liner is not None:
                clear[near] &= distance_to(cand[near], liner) > r + gap
            cand = cand[clear]
        return cand

    area = math.pi * big_r**2 if liner is None else _polygon_area(liner)
    area -= sum(_inside_area(bar, big_r) for bar in bars)
    return "grains.count", np.array([-big_r, -big_r]), area, draw


def _polygon_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)))


def _inside_area(bar: np.ndarray, big_r: float) -> float:
    """Area (cm²) of a bar inside the drum, to a grid's accuracy (for the fill check only)."""
    lo, hi = bar.min(axis=0), bar.max(axis=0)
    g = np.stack(np.meshgrid(*(np.linspace(lo[k], hi[k], 64) for k in (0, 1))), -1)
    g = g.reshape(-1, 2)
    inside = (signed_distance(g, bar)[0] < 0.0) & (np.hypot(g[:, 0], g[:, 1]) < big_r)
    return float(np.mean(inside) * np.prod(hi - lo))


def _place(idx: int, rng: np.random.Generator, rad: np.ndarray, pos: np.ndarray,
           grid: dict[tuple[int, int], list[int]], draw, lo: np.ndarray, cell: float,
           gap: float) -> bool:
    """Place grain ``idx`` at the first candidate clear of the grains placed so far (in
    ``grid``, cells of side ``cell`` from ``lo``); False after :data:`TRIES` batches."""
    r = rad[idx]
    for _attempt in range(TRIES):
        cand = draw(rng, r)
        cells = ((cand - lo) / cell).astype(np.int64)
        for c in range(len(cand)):
            cx, cy = int(cells[c, 0]), int(cells[c, 1])
            near = [k for dx in (-1, 0, 1) for dy in (-1, 0, 1)
                    for k in grid.get((cx + dx, cy + dy), ())]
            if near:
                d = np.hypot(*(pos[near] - cand[c]).T)
                if np.any(d < rad[near] + r + gap):
                    continue
            pos[idx] = cand[c]
            grid.setdefault((cx, cy), []).append(idx)
            return True
    return False
