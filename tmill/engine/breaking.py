"""Grains that break while the mill turns (``[breakage]``): the check, the pieces, the record.

Every ``check_interval`` once the drum turns, :class:`Breaker` finds the grains that break:

- ``threshold``: P_i ≥ ``pressure`` at the check (the pressures of that state);
- ``weibull``: with probability 1 − exp(−h_i Δt) of the Weibull hazard h_i at the check's
  pressure, Δt the check interval;
- ``energy``: each grain carries a specific fracture energy drawn at its birth from the
  log-normal of :class:`tmill.fracture.ImpactFracture` (median E₅₀(d), σ_ln); every impact that
  ended since the last check gives it its share e of the impact's energy, and e ≥ its fracture
  energy breaks it (Tavares & King 1998: the probability is then F(e) for a fresh grain); with
  ``damage`` a weaker impact lowers the fracture energy by the factor 1 − D (Tavares & King
  2002), in the order the impacts ended.

Each broken grain becomes pieces (tmill.scene.fragments: mass, momentum and angular momentum
kept); pieces below ``min_radius`` leave as fines, their mass booked. The simulation then
continues with the new grain table (:meth:`Simulation.replace_grains`). Random draws come from
generators seeded by (the scene's seed, the step, the grain's id), so a resumed run draws the
same numbers without carrying a generator's state. cgs units.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tmill.engine.grains import GrainTable
from tmill.engine.triggers import Every
from tmill.frame import Breakages, Collisions

#: Streams of the scene's seed used here (the insertion uses the seed alone).
_CHECK, _PIECES, _STRENGTH = 0xB4EA, 0xF4A6, 0x57E6


class Breaker:
    """The breakage process of one simulation; ``operation()`` is its check."""

    def __init__(self, sim: Any) -> None:
        from tmill import fracture

        scene = sim.scene
        self.sim = sim
        self.section = b = scene.breakage
        self.seed = int(scene.grains.seed)
        self.every = max(1, int(round(b.check_interval / scene.dt)))
        self.interval = self.every * scene.dt
        # Grinding starts at the first recorded frame: it shows the feed, and every event
        # falls inside the record.
        self.start = scene.schedule.measure_start + scene.schedule.frame_every
        self.next_id = sim.n
        #: Mass that left as fines since step 0 (g).
        self.fines_mass = 0.0
        self._pending: list[Breakages] = []
        self._marked: set[int] = set()  # ids the impacts of this interval broke
        names = [s.name for s in scene.species]
        self._species = names.index(b.species) if b.species is not None else None
        self.weibull = fracture.WeibullStress(sigma0=b.sigma0, modulus=b.modulus, r0=b.r0,
                                              dim=b.dim, tau=b.tau, thickness=b.thickness)
        self.impact = fracture.ImpactFracture(e_inf=b.e_inf, d0=b.d0, phi=b.phi,
                                              sigma_ln=b.sigma_ln, energy=b.energy,
                                              split=b.split, damage=b.damage, gamma=b.gamma)
        if b.model == "energy":
            g = sim.grains
            sim.grains = g.with_strength(self._strength(g))

    def operation(self):
        from tmill.engine.simulation import Operation

        return Operation(Every(self.every, start=self.start), self.check, "breakage")

    # -- the criteria ------------------------------------------------------------------------
    def _may_break(self, g: GrainTable) -> np.ndarray:
        """(N,) bool: the grains of the breaking material (all without ``species``)."""
        if self._species is None:
            return np.ones(len(g), dtype=bool)
        return g.species == self._species

    def _strength(self, g: GrainTable) -> np.ndarray:
        """Each grain's specific fracture energy (erg/g), drawn by its id (NaN: never breaks
        by impact)."""
        z = np.array([np.random.default_rng([self.seed, _STRENGTH, int(i)]).standard_normal()
                      for i in g.ids])
        e = self.impact.median(2.0 * g.radius) * np.exp(self.impact.sigma_ln * z)
        return np.where(self._may_break(g), e, np.nan)

    def observe(self, events: Collisions) -> None:
        """The impact criterion: grains (by scene index) of ``events`` (sorted by end) that
        the impacts broke are marked; with damage the others are weakened."""
        if self.section.model != "energy" or len(events) == 0:
            return
        g = self.sim.grains
        grain, e = _incidences(events, g.mass, self.impact)
        strength = g.strength.copy()
        for k, ek in zip(grain, e, strict=True):
            s = strength[k]
            if not s > 0.0 or g.ids[k] in self._marked:
                continue
            if ek >= s:
                self._marked.add(int(g.ids[k]))
            elif self.impact.damage and ek > 0.0:
                from tmill.fracture import damage

                strength[k] = s * (1.0 - float(damage(np.array([ek / s]),
                                                      self.impact.gamma)[0]))
        self.sim.grains = g.with_strength(strength)

    def _broken(self, sim: Any) -> np.ndarray:
        """Table rows of the grains that break at this check, ascending."""
        g = sim.grains
        model = self.section.model
        if model == "energy":
            hit = np.isin(g.ids, np.fromiter(self._marked, dtype=np.int64, count=len(
                self._marked)))
            self._marked.clear()
            return np.nonzero(hit)[0]
        pressure = sim.state()["pressure"]
        if model == "threshold":
            hit = pressure >= self.section.pressure
        else:
            h = self.weibull.hazard(pressure, g.radius)
            u = np.random.default_rng([self.seed, _CHECK, sim.step]).random(len(g))
            hit = u < -np.expm1(-h * self.interval)
        return np.nonzero(hit & self._may_break(g))[0]

    # -- the event ---------------------------------------------------------------------------
    def check(self, sim: Any) -> None:
        rows = self._broken(sim)
        if rows.size == 0:
            return
        from tmill.engine.regrain import GrainChange

        change = GrainChange.from_sim(sim)
        record = self._pieces(sim, change, rows)
        sim.replace_grains(change.result())
        self._pending.append(record)

    def _pieces(self, sim: Any, change: Any, rows: np.ndarray) -> Breakages:
        """Break the grains of ``rows`` in ``change``; their record."""
        from tmill.scene.fragments import kinetic_energy_change, place_fragments

        b, g = self.section, sim.grains
        cols: dict[str, list] = {name: [] for name, _ in Breakages.EVENT_FIELDS
                                 + Breakages.PIECE_FIELDS}
        for e, k in enumerate(rows):
            rng = np.random.default_rng([self.seed, _PIECES, sim.step, int(g.ids[k])])
            v, w = change.velocity(k), change.spin(k)
            p = place_fragments(change.position(k), v, w, float(g.radius[k]),
                                float(g.mass[k]), float(g.inertia[k]), b.fragments, rng)
            keep = p.placed_radius >= b.min_radius
            ids = np.full(len(keep), -1, dtype=np.int64)
            ids[keep] = np.arange(self.next_id, self.next_id + int(keep.sum()))
            self.next_id += int(keep.sum())
            fines = float(p.mass[~keep].sum())
            self.fines_mass += fines
            change.split(k, p, keep, ids[keep])
            for name, value in (("step", sim.step), ("parent", g.ids[k]),
                            ("parent_radius", g.radius[k]), ("parent_mass", g.mass[k]),
                            ("fines_mass", fines),
                            ("energy", kinetic_energy_change(v, w, float(g.mass[k]),
                                                             float(g.inertia[k]), p))):
                cols[name].append(value)
            for name, values in (("piece_event", np.full(len(keep), e)), ("piece_id", ids),
                                 ("piece_radius", p.placed_radius), ("piece_mass", p.mass)):
                cols[name].extend(values)
        if b.model == "energy":
            change.strength = self._strength
        return Breakages(**{name: np.asarray(cols[name], dtype=t) for name, t in
                            Breakages.EVENT_FIELDS + Breakages.PIECE_FIELDS})

    def take(self) -> Breakages:
        """The events since the last call (a frame's)."""
        out = Breakages.concat(self._pending)
        self._pending = []
        return out

    # -- checkpoints -------------------------------------------------------------------------
    def to_checkpoint(self) -> dict[str, Any]:
        pending = Breakages.concat(self._pending)
        out: dict[str, Any] = {"breakage_next_id": self.next_id,
                               "breakage_fines": self.fines_mass,
                               "breakage_marked": np.array(sorted(self._marked), np.int64)}
        for name, _ in Breakages.EVENT_FIELDS + Breakages.PIECE_FIELDS:
            out[f"breakage_{name}"] = getattr(pending, name)
        return out

    def from_checkpoint(self, ckpt: dict[str, Any]) -> None:
        self.next_id = int(ckpt["breakage_next_id"])
        self.fines_mass = float(ckpt["breakage_fines"])
        self._marked = {int(i) for i in np.asarray(ckpt["breakage_marked"])}
        self._pending = [Breakages(**{name: np.asarray(ckpt[f"breakage_{name}"], dtype=t)
                                      for name, t in Breakages.EVENT_FIELDS
                                      + Breakages.PIECE_FIELDS})]


def _incidences(events: Collisions, mass: np.ndarray, model: Any) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """Each impact's grains (scene indices, (K,)) and their specific energies (erg/g, (K,)),
    in the events' order, grain i before grain j: the impact energy ½ m_eff v_n² (or the
    dissipated e_n + e_t) split between the two grains as ``model.split`` says."""
    m = np.asarray(mass, dtype=np.float64)
    wall = events.j < 0
    mi = m[events.i]
    mj = np.where(wall, 1.0, m[np.maximum(events.j, 0)])  # (1.0: unused at a wall)
    if model.energy == "impact":
        meff = np.where(wall, mi, mi * mj / (mi + mj))
        vn = np.maximum(events.vn, 0.0)
        energy = 0.5 * meff * vn * vn
    else:
        energy = events.e_n + events.e_t
    if model.split == "compliance":
        share = np.where(wall, 1.0, 0.5)
    else:
        share = np.where(wall, 1.0, mj / (mi + mj))
    # Interleave i and j per event so a grain's impacts are applied in end order.
    grain = np.stack([events.i, np.where(wall, -1, events.j)], axis=1).ravel()
    e = np.stack([share * energy / mi, (1.0 - share) * energy / mj], axis=1).ravel()
    keep = grain >= 0
    return grain[keep].astype(np.int64), e[keep]
