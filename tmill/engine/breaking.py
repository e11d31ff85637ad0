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
generators seeded by the scene's seed with the check's step (Weibull, one number per id; the
pieces' arrangement, per parent id) or with the grain's id alone (its fracture energy), so a
resumed run draws the same numbers without carrying a generator's state. The contacts a broken
grain had open end with it, at the check's step, as recorded events. cgs units.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np

from tmill.engine.grains import GrainTable
from tmill.engine.triggers import Every
from tmill.frame import Breakages, Collisions

if TYPE_CHECKING:
    from tmill.engine.regrain import GrainChange
    from tmill.engine.simulation import Operation, Simulation
    from tmill.fracture import ImpactFracture

#: Streams of the scene's seed used here (the insertion uses the seed alone).
_CHECK, _PIECES, _STRENGTH = 0xB4EA, 0xF4A6, 0x57E6


class Breaker:
    """The breakage process of one simulation; ``operation()`` is its check."""

    def __init__(self, sim: Simulation) -> None:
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
        # Each material's normal stiffness (g/s²), for the compliance split of an impact.
        self._stiffness = (np.array([s.stiffness for s in scene.species]) if scene.species
                           else np.array([scene.contact.stiffness]))
        self.weibull = fracture.WeibullStress(sigma0=b.sigma0, modulus=b.modulus, r0=b.r0,
                                              dim=b.dim, tau=b.tau, thickness=b.thickness)
        self.impact = fracture.ImpactFracture(e_inf=b.e_inf, d0=b.d0, phi=b.phi,
                                              sigma_ln=b.sigma_ln, energy=b.energy,
                                              split=b.split, damage=b.damage, gamma=b.gamma)
        if b.model == "energy":
            g = sim.grains
            sim.grains = g.with_strength(self._strength(g))

    def operation(self) -> Operation:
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
        """The impact criterion: the grains (table rows) of ``events`` (sorted by end) that
        the impacts broke are marked; with damage the others are weakened. Impacts that ended
        before the grinding started do not count."""
        if self.section.model != "energy":
            return
        events = events.select(events.end > self.start)  # grinding starts at the first frame
        if len(events) == 0:
            return
        from tmill.fracture import damage

        g = self.sim.grains
        grain, e = _incidences(events, g.mass, self._stiffness[g.species], self.impact)
        strength = g.strength.copy()
        marked = np.isin(g.ids, np.fromiter(self._marked, np.int64, len(self._marked)))
        # A grain's impacts apply in the order they ended; different grains' are independent,
        # so round r takes every grain's r-th impact at once.
        for rows in _rounds(grain):
            k, ek = grain[rows], e[rows]
            s = strength[k]
            alive = (s > 0.0) & ~marked[k]
            hit = alive & (ek >= s)
            marked[k[hit]] = True
            if self.impact.damage:
                weak = alive & ~hit & (ek > 0.0)
                kw = k[weak]
                strength[kw] = s[weak] * (1.0 - damage(ek[weak] / s[weak], self.impact.gamma))
        self._marked = {int(i) for i in g.ids[marked]}
        self.sim.grains = g.with_strength(strength)

    def _broken(self, sim: Simulation) -> np.ndarray:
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
            # One number per id, so a grain's draw does not depend on the others'.
            u = np.random.default_rng([self.seed, _CHECK, sim.step]).random(self.next_id)[g.ids]
            hit = u < -np.expm1(-h * self.interval)
        return np.nonzero(hit & self._may_break(g))[0]

    # -- the event ---------------------------------------------------------------------------
    def check(self, sim: Simulation) -> None:
        rows = self._broken(sim)
        if rows.size == 0:
            return
        from tmill.engine.regrain import GrainChange, boundary_codes

        change = GrainChange.from_sim(sim)
        if sim.spec.collisions:
            # The broken grains' open contacts end with them: recorded, and their impact
            # shares count for the partners that stay.
            ended = change.ended(rows, sim.step, boundary_codes(sim, change.state.q[0, :, :2]))
            self.observe(ended)
            sim.end_contacts(ended)
            change = GrainChange(dataclasses.replace(change.state, grains=sim.grains),
                                 sim.scene.dt)
        record = self._pieces(sim, change, rows)
        sim.replace_grains(change.result(self._strength if self.section.model == "energy"
                                         else None))
        self._marked &= {int(i) for i in sim.grains.ids}  # the broken grains' marks go
        self._pending.append(record)

    def _pieces(self, sim: Simulation, change: GrainChange, rows: np.ndarray) -> Breakages:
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


def _rounds(grain: np.ndarray) -> list[np.ndarray]:
    """Indices into ``grain`` (K,) by round: round r holds each grain's r-th entry, in order."""
    if grain.size == 0:
        return []
    order = np.argsort(grain, kind="stable")
    g = grain[order]
    first = np.r_[0, np.flatnonzero(np.diff(g)) + 1]
    rank = np.arange(g.size) - np.repeat(first, np.diff(np.r_[first, g.size]))
    return [np.sort(order[rank == r]) for r in range(int(rank.max()) + 1)]


def _incidences(events: Collisions, mass: np.ndarray, stiffness: np.ndarray,
                model: ImpactFracture) -> tuple[np.ndarray, np.ndarray]:
    """Each impact's grains (table rows, (K,)) and their specific energies (erg/g, (K,)), in
    the events' order, grain i before grain j: the impact energy ½ m_eff v_n² (or the
    dissipated e_n + e_t) split between the two grains as ``model.split`` says —
    ``"compliance"``: in proportion to each grain's compliance 1/Y (``stiffness`` (N,) g/s²,
    the grains' materials; all of it to the grain at a rigid wall), ``"kinetic"``: m_j/(m_i +
    m_j)."""
    m = np.asarray(mass, dtype=np.float64)
    wall = events.j < 0
    jj = np.maximum(events.j, 0)
    mi = m[events.i]
    mj = np.where(wall, 1.0, m[jj])  # (1.0: unused at a wall)
    if model.energy == "impact":
        meff = np.where(wall, mi, mi * mj / (mi + mj))
        vn = np.maximum(events.vn, 0.0)
        energy = 0.5 * meff * vn * vn
    else:
        energy = events.e_n + events.e_t
    if model.split == "compliance":
        ki, kj = stiffness[events.i], stiffness[jj]
        share = np.where(wall, 1.0, kj / (ki + kj))
    else:
        share = np.where(wall, 1.0, mj / (mi + mj))
    # Interleave i and j per event so a grain's impacts are applied in end order.
    grain = np.stack([events.i, np.where(wall, -1, events.j)], axis=1).ravel()
    e = np.stack([share * energy / mi, (1.0 - share) * energy / mj], axis=1).ravel()
    keep = grain >= 0
    return grain[keep].astype(np.int64), e[keep]
