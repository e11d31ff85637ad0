"""The typed scene: one frozen dataclass per section, the run schedule, and the scene itself.

:class:`SceneConfig` is what a scene file says once validated (every default filled in); a run
file stores it as JSON and gives it back. :class:`Scene` is a ``SceneConfig`` with its grains
(the arrays that insertion or the explicit lists produced). The field names of each section are
the keys of :data:`tmill.scene.keys.SECTIONS` (a test keeps the two in step). Units are cgs.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

Vec2 = tuple[float, float]


@dataclass(frozen=True)
class GrainsSection:
    """``[grains]``: random insertion (count, radius, seed, region) or explicit grains."""

    count: int | None
    radius: Vec2 | None  # (min, max), cm
    seed: int
    region: tuple[float, ...] | None  # (xmin, ymin, xmax, ymax), cm
    positions: tuple[Vec2, ...] | None  # cm
    radii: tuple[float, ...] | None  # cm
    velocities: tuple[Vec2, ...] | None  # cm/s
    spins: tuple[float, ...] | None  # rad/s
    density: float  # g/cm³
    mass_model: str  # "disc" | "sphere"
    allow_overlap: bool


@dataclass(frozen=True)
class ContactSection:
    """``[contact]``: the pair law (``model``) and its parameters; the paper's law is
    ``haff_werner`` (normal spring-dashpot, Haff–Werner friction)."""

    stiffness: float  # Y, g/s² (hertz_history: g/(cm s²))
    gamma_n: float  # 1/s
    gamma_t: float  # 1/s
    mu: float
    clamp_normal: bool
    model: str = "haff_werner"  # a law of tmill.engine.contacts.LAWS
    stiffness_t: float | None = None  # k_t of the history models, g/s²; None: 2/7 of stiffness

    @property
    def history(self) -> bool:
        """The law keeps a tangential spring per contact (hooke_history, hertz_history)."""
        return self.model != "haff_werner"

    @property
    def hertz(self) -> bool:
        return self.model == "hertz_history"

    @property
    def kt(self) -> float:
        """Tangential spring constant (g/s²): ``stiffness_t``, default 2/7 of ``stiffness``."""
        return self.stiffness * 2.0 / 7.0 if self.stiffness_t is None else self.stiffness_t

    @property
    def tangential(self) -> bool:
        """Friction acts only if μ is positive and it has a spring or a dashpot to act through
        (else no torque is compiled): Haff–Werner needs γ_T > 0, the history laws k_t or γ_T."""
        if self.history:
            return self.mu > 0.0 and (self.kt > 0.0 or self.gamma_t > 0.0)
        return self.mu > 0.0 and self.gamma_t > 0.0


@dataclass(frozen=True)
class SpeciesSection:
    """``[[species]]``: one material of a scene with two or more, every value resolved (no
    None): its defaults came from ``[grains]`` (density, mass_model) and ``[contact]`` (the five
    contact values; ``stiffness_t``: ``contact.stiffness_t``, else 2/7 of ``stiffness``)."""

    name: str
    count: int
    radius: Vec2  # (min, max), cm; radii uniform in the range
    density: float  # g/cm³
    mass_model: str  # "disc" | "sphere"
    stiffness: float  # g/s² (hertz_history: g/(cm s²))
    stiffness_t: float  # g/s²
    gamma_n: float  # 1/s
    gamma_t: float  # 1/s
    mu: float


@dataclass(frozen=True)
class ContactPair:
    """``[[contact_pairs]]``: the contact values of a pair of two different materials, as given
    (None: not given, the mixing rule or ``[contact]`` decides; see
    :meth:`SceneConfig.pair_contact`). ``between`` holds two species names or ``"wall"``."""

    between: tuple[str, str]
    stiffness: float | None
    stiffness_t: float | None
    gamma_n: float | None
    gamma_t: float | None
    mu: float | None


@dataclass(frozen=True)
class LiftersSection:
    """``[mill.lifters]``: ``count`` bars turning with the drum, each ``height`` × ``width``
    (cm) with faces ``face_angle`` (degrees) from radial, or a convex ``polygon`` (cm, drum
    frame); the first bar's centre line at ``offset`` (degrees) from +x at t = 0. The outline
    is :func:`tmill.scene.lifters.lifter_outline`."""

    count: int
    height: float | None
    width: float | None
    face_angle: float
    offset: float
    polygon: tuple[Vec2, ...] | None


@dataclass(frozen=True)
class LinerSection:
    """``[mill.liner]``: the shell's inner outline, one period ``profile`` (cm, drum frame)
    repeated ``repeat`` times around the axis (:func:`tmill.scene.liner.liner_outline`)."""

    profile: tuple[Vec2, ...]
    repeat: int


@dataclass(frozen=True)
class MillSection:
    """``[mill]``: the drum, a circle of ``diameter`` (cm) turning at ``omega`` (rad/s, CCW),
    with optional lifter bars."""

    diameter: float
    omega: float
    lifters: LiftersSection | None = None
    liner: LinerSection | None = None

    @property
    def radius(self) -> float:
        return 0.5 * self.diameter


@dataclass(frozen=True)
class Wall:
    """``[[walls]]``: a straight static wall; grains live on the side ``normal`` (unit) points
    to. cm."""

    point: Vec2
    normal: Vec2


@dataclass(frozen=True)
class GravitySection:
    g: float  # cm/s², along −y


@dataclass(frozen=True)
class IntegratorSection:
    scheme: str  # "gear5" | "verlet"
    dt: float  # s
    gear_c0: float
    crossing_correction: bool


@dataclass(frozen=True)
class RunSection:
    """``[run]``: phase durations and the frame interval, s of simulated time."""

    settle_time: float
    spinup_time: float
    measure_time: float
    frame_interval: float


@dataclass(frozen=True)
class OutputSection:
    velocity: bool
    angle: bool
    omega: bool
    contacts: bool
    checkpoint_interval: float  # s of wall-clock time
    collisions: bool = False  # contact events between frames (tmill.frame.Collisions)
    wear: bool = False  # sliding work per shell sector and lifter face
    wear_sectors: int = 72


@dataclass(frozen=True)
class BreakageSection:
    """``[breakage]``: grains that break while the mill turns (docs/comminution.md).

    Every ``check_interval`` (s) each grain that may break (``species``: that material only;
    None: every grain) is tested by ``model``: ``"threshold"`` breaks it when its pressure
    P_i ≥ ``pressure`` (dyn); ``"weibull"`` with probability 1 − exp(−h Δt) of the Weibull
    hazard h of :class:`tmill.fracture.WeibullStress` (``sigma0`` dyn/cm², ``modulus``,
    ``r0`` cm, ``dim``, ``tau`` s, ``thickness`` cm); ``"energy"`` by the impacts that ended
    since the last check, log-normal in the specific energy as
    :class:`tmill.fracture.ImpactFracture` (``e_inf`` erg/g, ``d0`` cm, ``phi``, ``sigma_ln``,
    ``energy``, ``split``), with Tavares–King ``damage`` of coefficient ``gamma``. A broken
    grain becomes pieces of mass fractions ``fragments`` (a tuple summing to exactly 1; the key
    also takes a count k: k equal pieces) placed by
    :func:`tmill.scene.fragments.place_fragments` at the radius s·R√f where they fit inside
    it; pieces below ``min_radius`` (cm) leave as fines. The engine holds ``capacity`` × the
    initial count grain slots."""

    model: str  # "weibull" | "energy" | "threshold"
    check_interval: float
    fragments: tuple[float, ...]
    min_radius: float
    species: str | None
    capacity: float
    pressure: float
    sigma0: float
    modulus: float
    r0: float
    dim: float
    tau: float
    thickness: float
    e_inf: float
    d0: float
    phi: float
    sigma_ln: float
    energy: str
    split: str
    damage: bool
    gamma: float


@dataclass(frozen=True)
class EngineSection:
    skin: float | None  # cm; None: 1.6 × the smallest radius
    steps_per_call: int
    guard_overlap: float
    parallel: str  # "auto" | "on" | "off"
    parallel_min_n: int
    spatial_sort: bool
    list_sizing: str = "auto"  # "auto" | "bound" | "measured" (engine/sizing.py)
    list_headroom: float = 1.5


#: Section name → its dataclass (entries of ``walls``, ``species`` and ``contact_pairs`` are
#: :class:`Wall`, :class:`SpeciesSection` and :class:`ContactPair`).
SECTION_TYPES: dict[str, type] = {
    "grains": GrainsSection,
    "species": SpeciesSection,
    "contact": ContactSection,
    "contact_pair": ContactPair,
    "mill": MillSection,
    "lifters": LiftersSection,
    "liner": LinerSection,
    "wall": Wall,
    "gravity": GravitySection,
    "integrator": IntegratorSection,
    "run": RunSection,
    "output": OutputSection,
    "engine": EngineSection,
    "breakage": BreakageSection,
}


def _frozen(value: Any) -> Any:
    """Lists (as TOML and JSON give them) → tuples, recursively, so sections are hashable."""
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    return value


def _plain(value: Any) -> Any:
    """The inverse of :func:`_frozen`: tuples → lists, for JSON and TOML-shaped dicts."""
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def section_from(name: str, values: dict[str, Any]) -> Any:
    """The typed section ``name`` from its validated values (a dict with every key)."""
    cls = SECTION_TYPES[name]
    return cls(**{f.name: _frozen(values[f.name]) for f in dataclasses.fields(cls)
                  if f.name in values})  # sub-tables are attached after (load.resolve)


def section_dict(section: Any) -> dict[str, Any]:
    """A typed section as the plain dict of its keys (lists, not tuples)."""
    return {f.name: _plain(getattr(section, f.name)) for f in dataclasses.fields(section)}


@dataclass(frozen=True)
class Schedule:
    """The run's phases in whole steps: the drum rests while grains settle, then turns at Ω;
    frames are recorded every ``frame_every`` steps after the spin-up.

    Steps ``[0, settle)`` run at Ω = 0, ``[settle, total)`` at Ω; frame ``k`` (1-based) is taken
    at step ``measure_start + k·frame_every``. Times convert to steps once, rounded.
    """

    dt: float  # s
    omega: float  # rad/s, 0 without a drum
    settle_steps: int
    spinup_steps: int
    measure_steps: int
    frame_every: int

    @classmethod
    def of(cls, dt: float, run: RunSection, omega: float) -> Schedule:
        def steps(time: float) -> int:
            return int(round(time / dt))

        return cls(dt=dt, omega=omega, settle_steps=steps(run.settle_time),
                   spinup_steps=steps(run.spinup_time), measure_steps=steps(run.measure_time),
                   frame_every=max(1, steps(run.frame_interval)))

    @property
    def measure_start(self) -> int:
        return self.settle_steps + self.spinup_steps

    @property
    def n_frames(self) -> int:
        return self.measure_steps // self.frame_every

    @property
    def total_steps(self) -> int:
        return self.measure_start + self.n_frames * self.frame_every

    def drum_angle(self, step: int) -> float:
        """The drum's angle (rad, CCW) after ``step`` steps: 0 while the grains settle, then
        Ω·dt·(step − settle)."""
        return self.omega * self.dt * max(0, int(step) - self.settle_steps)

    def omega_at(self, step: int) -> float:
        """Drum angular velocity (rad/s) while integrating from ``step`` to ``step + 1``."""
        return 0.0 if step < self.settle_steps else self.omega

    def phases(self, start: int, steps: int) -> list[tuple[int, float]]:
        """``steps`` steps from ``start`` as runs of constant drum speed: [(steps, Ω)]."""
        out: list[tuple[int, float]] = []
        if start < self.settle_steps and steps > 0:
            k = min(steps, self.settle_steps - start)
            out.append((k, 0.0))
            steps -= k
        if steps > 0:
            out.append((steps, self.omega))
        return out

    def phase(self, step: int) -> str:
        """"settle", "spin-up" or "measure": the phase that step ``step`` is in."""
        if step < self.settle_steps:
            return "settle"
        return "spin-up" if step < self.measure_start else "measure"

    def remaining(self, step: int) -> int:
        """Steps left in the schedule after ``step`` (0 once it is complete)."""
        return max(0, self.total_steps - int(step))

    def frame_steps(self) -> range:
        """The steps at which frames are recorded."""
        first = self.measure_start + self.frame_every
        return range(first, self.total_steps + 1, self.frame_every)


@dataclass(frozen=True)
class SceneConfig:
    """A validated scene without its grain arrays: what a run file stores and gives back."""

    name: str
    description: str
    grains: GrainsSection
    contact: ContactSection
    mill: MillSection | None  # None: no drum
    walls: tuple[Wall, ...]
    gravity: GravitySection
    integrator: IntegratorSection
    run: RunSection
    output: OutputSection
    engine: EngineSection
    species: tuple[SpeciesSection, ...]  # () without [[species]]
    contact_pairs: tuple[ContactPair, ...]
    contact_mixing: str  # "series_geometric" | "none"
    breakage: BreakageSection | None  # None: grains never break

    @property
    def dt(self) -> float:
        return self.integrator.dt

    @property
    def has_drum(self) -> bool:
        return self.mill is not None

    @property
    def has_boundary(self) -> bool:
        """A drum or a straight wall: grain–wall contacts exist (m_eff = m_i)."""
        return self.mill is not None or bool(self.walls)

    @property
    def drum_omega(self) -> float:
        return self.mill.omega if self.mill is not None else 0.0

    @functools.cached_property
    def schedule(self) -> Schedule:
        return Schedule.of(self.dt, self.run, self.drum_omega)

    @property
    def materials(self) -> tuple[str, ...]:
        """Names of the materials by index: the species, then ``"wall"`` (index
        ``len(species)``); without species ``("grains", "wall")``."""
        names = tuple(s.name for s in self.species) if self.species else ("grains",)
        return (*names, "wall")

    @functools.cached_property
    def _pair_laws(self) -> dict[tuple[int, int], ContactSection]:
        from tmill.scene.species import pair_laws

        return pair_laws(self)

    def pair_contact(self, a: int, b: int) -> ContactSection:
        """The contact law of a pair of materials ``a``, ``b`` (order does not matter): species
        indices, with ``len(species)`` for the walls' material. Without species, 0 (the grains)
        and 1 (the walls) both give ``contact``. ``model`` and ``clamp_normal`` are always
        ``contact``'s; with species ``stiffness_t`` is resolved (a float). The values come from
        ``[[contact_pairs]]``, else the ``contact_mixing`` rule (docs/model.md). Walls never
        touch each other; the wall–wall entry is the walls' material with itself (``contact``'s
        values), so that a full (S+1)² table can be built."""
        n = len(self.materials)
        for k in (a, b):
            if not 0 <= int(k) < n:
                raise IndexError(f"material index {k} out of range 0..{n - 1} "
                                 f"({', '.join(self.materials)})")
        if not self.species:
            return self.contact
        return self._pair_laws[min(int(a), int(b)), max(int(a), int(b))]

    def to_dict(self) -> dict[str, Any]:
        """The resolved scene as a TOML-shaped dict (every key, defaults filled in)."""
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for name in ("grains", "contact", "mill", "gravity", "integrator", "run", "output",
                     "engine"):
            section = getattr(self, name)
            out[name] = None if section is None else section_dict(section)
        if self.mill is not None:
            # A smooth drum keeps the dict it had before lifters and liners existed.
            for sub in ("lifters", "liner"):
                if out["mill"].pop(sub) is not None:  # (the keys it does not use left out)
                    out["mill"][sub] = {k: v for k, v in
                                        section_dict(getattr(self.mill, sub)).items()
                                        if v is not None}
        out["walls"] = [section_dict(w) for w in self.walls]
        # Scenes of one material keep the dict they had before species existed (the run
        # file's scene_json and the checkpoint digest are made from it).
        if self.species:
            out["species"] = [section_dict(s) for s in self.species]
            out["contact_pairs"] = [{k: v for k, v in section_dict(p).items() if v is not None}
                                    for p in self.contact_pairs]
            out["contact_mixing"] = self.contact_mixing
        # Likewise scenes whose grains never break.
        if self.breakage is not None:
            out["breakage"] = section_dict(self.breakage)
        return out

    def config(self) -> SceneConfig:
        """The sections alone (a :class:`Scene` drops its grains)."""
        return SceneConfig(**{f.name: getattr(self, f.name)
                              for f in dataclasses.fields(SceneConfig)})


@dataclass(frozen=True, eq=False)
class Scene(SceneConfig):
    """A validated scene with its grains, computed once.

    Arrays (numpy, float64): ``position`` (N, 2) cm, ``velocity`` (N, 2) cm/s, ``spin`` (N,)
    rad/s, ``radius`` (N,) cm, ``mass`` (N,) g, ``inertia`` (N,) g cm²; ``species_id`` (N,)
    int32, each grain's index into ``species`` (zeros without species). ``source`` is the TOML
    text as given (provenance), "" for dict scenes.
    """

    source: str
    position: np.ndarray
    velocity: np.ndarray
    spin: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    species_id: np.ndarray

    @property
    def n(self) -> int:
        return int(self.radius.shape[0])

    @property
    def skin(self) -> float:
        """Verlet-list skin (cm): ``engine.skin`` or 1.6 × the smallest radius (docs/model.md:
        fewer list builds for a slightly longer list)."""
        s = self.engine.skin
        return float(s) if s is not None else 1.6 * float(self.radius.min())

    def contact_time(self) -> float:
        """Shortest contact duration t_c (s) over grain pairs and grain–wall pairs (with species:
        over every pair of materials, each with its own law and lightest effective mass)."""
        from tmill.scene.timescales import contact_time, min_meff, species_contact_time

        if self.species:
            return species_contact_time(self, self.mass, self.radius, self.species_id)
        return contact_time(self.contact, min_meff(self.mass, self.has_boundary),
                            float(self.radius.min()))

    def dt_bound(self) -> tuple[float, float]:
        """(stability bound on dt, recommended dt) in s for this scene's stiffest contact (with
        species: the smallest over every pair of materials, each with its own law and the
        lightest effective mass of that pair)."""
        from tmill.scene.timescales import max_stable_dt, species_dt_bound

        if self.species:
            bound, rec, _pair = species_dt_bound(self, self.mass, self.radius, self.species_id)
            return bound, rec
        return max_stable_dt(self.contact, self.integrator, self.mass, self.has_boundary,
                             float(self.radius.min()), self.grains.mass_model)
