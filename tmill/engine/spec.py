"""Compile-time description of a scene's physics.

A :class:`Spec` freezes everything the kernels need into plain Python values; the kernels read
them with ``ti.static`` so only the physics a scene uses is compiled (no drum code without a drum,
no tangential force when μ = 0 or γ_T = 0, no gravity term when g = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tmill.errors import SceneError
from tmill.scene import Scene

#: Gear 5th-order corrector coefficients c₁…c₅ (c₀ comes from the scene), Nordsieck form.
GEAR_C = (251.0 / 360.0, 1.0, 11.0 / 18.0, 1.0 / 6.0, 1.0 / 60.0)


@dataclass(frozen=True)
class Spec:
    """Frozen physics and sizes of one simulation (cgs)."""

    n: int
    contact_law: str  # a name in engine.contacts.LAWS
    scheme: str  # "gear5" | "verlet"
    dt: float
    gear_c: tuple[float, ...]  # (c0, c1, ..., c5)
    stiffness: float
    stiffness_t: float  # k_t of the history laws (g/s²); unused by haff_werner
    gamma_n: float
    gamma_t: float
    mu: float
    clamp_normal: bool
    crossing_correction: bool  # one-step impulse correction where contacts start and end
    tangential: bool  # False when μ = 0 or γ_T = 0: no tangential force, no torque compiled
    gravity: float  # 0.0: not compiled
    drum_radius: float  # 0.0: no drum
    walls: tuple[tuple[float, float, float, float], ...]  # (px, py, nx, ny)
    skin: float
    grid_lo: tuple[float, float]
    cell: float
    ncx: int
    ncy: int
    nb_capacity: int
    guard_overlap: float
    spatial_sort: bool  # permute grains into cell order at every list build
    # The parallel step (parallel.py) instead of the serial K-step kernel, and its scheme:
    # "" (serial), "strips" (CPU threads) or "pairs" (GPUs).
    parallel: str
    track_dissipation: bool
    # Materials (species and the walls' material, last) and the law's coefficients per pair
    # of materials, row-major: (Y, k_t, γ_N, γ_T, μ). 0 and (): one material, the scalars above.
    materials: int = 0
    coeffs: tuple[tuple[float, float, float, float, float], ...] = ()
    # Record every contact from first touch to release (``output.collisions``; collisions.py).
    collisions: bool = False
    # The list is sized by measured pairs and may outgrow nb_capacity (sizing.py): builds then
    # record the length they needed.
    list_grows: bool = False
    # Lifter bars (boundaries/lifters.py): bar 0's outline in the drum frame (CCW, cm), how many,
    # the angle of its centroid (rad) and its distance from the axis (cm). (): none.
    lifters: tuple[tuple[float, float], ...] = ()
    lifter_count: int = 0
    lifter_centre: float = 0.0
    lifter_inner: float = 0.0
    # A profiled liner in place of the drum's circle (boundaries/liner.py): its outline in the
    # drum frame (CCW, cm), its distance from the axis and the largest grain radius (cm).
    liner: tuple[tuple[float, float], ...] = ()
    liner_inner: float = 0.0
    liner_reach: float = 0.0
    settle_steps: int = 0  # the drum angle is Ω dt (step − settle) (Schedule.drum_angle)
    # Sliding work per shell sector and lifter face (wear.py): sectors, 0 without.
    wear_sectors: int = 0
    # Grains that break (``[breakage]``): ``n`` is then the slots' capacity and the kernels
    # loop over the live count ``State.n_live``.
    variable: bool = False

    @property
    def has_drum(self) -> bool:
        return self.drum_radius > 0.0

    @property
    def has_lifters(self) -> bool:
        return self.lifter_count > 0

    @property
    def has_liner(self) -> bool:
        return len(self.liner) > 0

    @property
    def drum_slots(self) -> int:
        """Boundary slots of the shell: 1 for the drum's circle, one per parity of the segment
        index for a liner (three for an odd count: tmill.scene.liner.slots), 0 without."""
        if not self.has_drum:
            return 0
        return (2 if len(self.liner) % 2 == 0 else 3) if self.has_liner else 1

    @property
    def wear_bins(self) -> int:
        """Bins of the wear record: the shell sectors, then each bar's edges (bar-major)."""
        return self.wear_sectors + self.lifter_count * len(self.lifters)

    @property
    def history(self) -> bool:
        """The law keeps a tangential spring per contact (grain pairs and grain–wall)."""
        return self.contact_law != "haff_werner"

    @property
    def species(self) -> bool:
        """Two or more materials: the law reads its coefficients per pair (compiled only then)."""
        return self.materials > 0

    @property
    def n_boundaries(self) -> int:
        """Boundary slots of a grain: the shell's (:attr:`drum_slots`, from index 0), the
        straight walls', then the lifter bars' (one: a grain touches one bar at a time)."""
        return self.drum_slots + len(self.walls) + (1 if self.has_lifters else 0)

    @property
    def rebuild_d2(self) -> float:
        """Squared displacement (cm²) since the last list build beyond which the list is
        rebuilt before the next force evaluation: (0.45 × skin)², a margin below the skin/2
        up to which the list stays exact."""
        return (0.45 * self.skin) ** 2

    @property
    def n_cells(self) -> int:
        return self.ncx * self.ncy

    @property
    def contact_capacity(self) -> int:
        return self.nb_capacity + self.n * self.n_boundaries

    @property
    def events_per_step(self) -> int:
        """A bound on the contacts that can end in one step: those touching at its start. Discs
        whose overlaps stay below the guard form a nearly planar contact graph (≤ 3N pairs);
        4N pairs and one contact per grain and boundary leave margin."""
        return min(self.nb_capacity, 4 * self.n) + self.n * self.n_boundaries

    @property
    def event_capacity(self) -> int:
        """Rows of the engine's event buffer: a kernel call stops taking steps once fewer than
        :attr:`events_per_step` rows are free, and the host drains the buffer after each."""
        return 2 * self.events_per_step + 4096


def neighbour_capacity(radius: np.ndarray, skin: float, guard: float) -> int:
    """Upper bound on the half Verlet list length.

    Partners of grain i have centres within ρ_i = R_i + R_max + skin. Each partner contains a
    disc of radius (1 − guard/2)·R_min around its centre that no other partner's core overlaps
    while overlaps stay below the guard, so a packing bound (density ≤ π/√12) on a disc of radius
    ρ_i + core caps the count. Summed over grains this also bounds the half list.
    """
    rmin, rmax = float(radius.min()), float(radius.max())
    core = max(1e-6, (1.0 - 0.5 * guard)) * rmin
    rho = radius + rmax + skin
    per = np.floor(math.pi / math.sqrt(12.0) * ((rho + core) / core) ** 2) + 1
    return int(min(per.sum(), len(radius) * (len(radius) - 1) // 2) + 16)


def use_parallel(scene: Scene, arch: str) -> bool:
    """``engine.parallel``: on, off, or auto (GPUs always: a serial kernel would run on one GPU
    thread; CPUs from ``engine.parallel_min_n`` grains, where the threads beat the extra
    memory traffic of the parallel step, measured in docs/model.md). Scenes that record
    collisions or wear, or that break grains by impact, take the serial step; grains break on
    CPUs only."""
    eng = scene.engine
    if scene.breakage is not None and arch != "cpu":
        # The GPUs' pair scheme keeps a transposed list sized for a fixed grain count.
        raise SceneError("breakage", "grains that break are stepped on the CPU only; run "
                         "with --arch cpu")
    # Events and wear are summed in grain order by the serial step only (the impact criterion
    # reads the events).
    serial_only = [(f"output.{k} is", getattr(scene.output, k)) for k in ("collisions", "wear")]
    serial_only.append(("breakage.model = \"energy\" reads contact events,",
                        scene.breakage is not None and scene.breakage.model == "energy"))
    for what, used in serial_only:
        if used:
            if eng.parallel == "on":
                raise SceneError("engine.parallel", f"{what} recorded by the serial step "
                                 "only; set engine.parallel = \"auto\" or \"off\"")
            return False
    if eng.parallel != "auto":
        return eng.parallel == "on"
    return arch != "cpu" or scene.n >= eng.parallel_min_n


def make_spec(scene: Scene, track_dissipation: bool = False, arch: str = "cpu",
              nb_capacity: int | None = None) -> Spec:
    """The scene's Spec; ``nb_capacity``: the list's slots (None: the packing bound, which no
    list can outgrow)."""
    c = scene.contact
    integ = scene.integrator
    skin = scene.skin
    rmax = float(scene.radius.max())
    cell = 2.0 * rmax + skin
    if scene.mill is not None:
        r = scene.mill.radius
        lo = (-r, -r)
        span = (2 * r, 2 * r)
    else:
        # Without a drum the grid covers the initial grains with a margin; grains that leave it
        # are clamped into the border cells, which stays correct (clamping only merges cells).
        pmin = scene.position.min(axis=0) - 4 * cell
        pmax = scene.position.max(axis=0) + 4 * cell
        lo = (float(pmin[0]), float(pmin[1]))
        span = (float(pmax[0] - pmin[0]), float(pmax[1] - pmin[1]))
    ncx = max(1, int(span[0] / cell) + 1)
    ncy = max(1, int(span[1] / cell) + 1)
    # Keep memory bounded for sparse, far-flung explicit scenes: coarser cells are still correct.
    while ncx * ncy > 4 * scene.n + 4096:
        cell *= 1.5
        ncx, ncy = max(1, int(span[0] / cell) + 1), max(1, int(span[1] / cell) + 1)
    guard = scene.engine.guard_overlap
    materials, coeffs, tangential = _materials(scene)
    broken = _breakage(scene)
    # The impact criterion reads the contacts' records whether or not the run file keeps them.
    collisions = scene.output.collisions or broken.get("impacts", False)
    return Spec(
        n=broken.get("capacity", scene.n),
        contact_law=c.model,
        scheme=integ.scheme,
        dt=scene.dt,
        gear_c=(integ.gear_c0, *GEAR_C),
        stiffness=c.stiffness,
        stiffness_t=c.kt,
        gamma_n=c.gamma_n,
        gamma_t=c.gamma_t,
        mu=c.mu,
        clamp_normal=c.clamp_normal,
        crossing_correction=integ.crossing_correction,
        tangential=tangential,
        gravity=scene.gravity.g,
        drum_radius=scene.mill.radius if scene.mill is not None else 0.0,
        walls=tuple((w.point[0], w.point[1], w.normal[0], w.normal[1]) for w in scene.walls),
        skin=skin,
        grid_lo=lo,
        cell=cell,
        ncx=ncx,
        ncy=ncy,
        nb_capacity=(nb_capacity if nb_capacity is not None
                     else neighbour_capacity(broken.get("radii", scene.radius), skin, guard)),
        guard_overlap=guard,
        spatial_sort=scene.engine.spatial_sort,
        parallel=("strips" if arch == "cpu" else "pairs") if use_parallel(scene, arch) else "",
        # The events' dissipation is checked against the ledger's: both are kept.
        track_dissipation=track_dissipation or collisions,
        materials=materials,
        coeffs=coeffs,
        collisions=collisions,
        list_grows=nb_capacity is not None,
        settle_steps=scene.schedule.settle_steps,
        wear_sectors=scene.output.wear_sectors if scene.output.wear and scene.has_drum else 0,
        variable="capacity" in broken,
        **_lifters(scene),
        **_liner(scene),
    )


def capacity_of(scene: Scene) -> int:
    """Grain slots of a scene whose grains break: ``breakage.capacity`` × the initial count."""
    return int(math.ceil(scene.breakage.capacity * scene.n))


def _breakage(scene: Scene) -> dict:
    """What ``[breakage]`` changes in the Spec: the slots' capacity, the radii the list's
    packing bound is taken over (the grains, the other slots at ``min_radius``) and whether
    impacts are recorded."""
    b = scene.breakage
    if b is None:
        return {}
    cap = capacity_of(scene)
    # Pieces below min_radius leave as fines: no grain is smaller (one slot at least taken at
    # min_radius, so that the bound's smallest radius is it even at capacity 1).
    radii = np.concatenate([scene.radius, np.full(max(1, cap - scene.n), b.min_radius)])
    return {"capacity": cap, "radii": radii, "impacts": b.model == "energy"}


def _liner(scene: Scene) -> dict:
    """The Spec's liner fields (none without a liner)."""
    if scene.mill is None or scene.mill.liner is None:
        return {}
    from tmill.scene.liner import inner_radius, liner_outline

    return {"liner": tuple((float(x), float(y)) for x, y in liner_outline(scene.mill)),
            "liner_inner": inner_radius(scene.mill),
            "liner_reach": float(scene.radius.max())}


def _lifters(scene: Scene) -> dict:
    """The Spec's lifter fields (none without bars)."""
    if scene.mill is None or scene.mill.lifters is None:
        return {}
    from tmill.scene.lifters import angular_span, inner_radius, lifter_outline

    poly = lifter_outline(scene.mill)
    return {"lifters": tuple((float(x), float(y)) for x, y in poly),
            "lifter_count": scene.mill.lifters.count,
            "lifter_centre": angular_span(scene.mill)[0],
            "lifter_inner": inner_radius(scene.mill)}


def _materials(scene: Scene) -> tuple[int, tuple, bool]:
    """(materials, coefficients per pair, whether any pair has friction) of a scene with
    species; (0, (), [contact]'s) without."""
    if not scene.species:
        return 0, (), scene.contact.tangential
    m = len(scene.species) + 1
    laws = [scene.pair_contact(a, b) for a in range(m) for b in range(m)]
    coeffs = tuple((c.stiffness, c.kt, c.gamma_n, c.gamma_t, c.mu) for c in laws)
    return m, coeffs, any(c.tangential for c in laws)
