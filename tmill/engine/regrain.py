"""A simulation continuing with other grains: broken grains out, their pieces in.

:class:`GrainChange` takes the state of every grain in table order (Nordsieck values, position
at the last force evaluation, present radius) and the springs and contact records of the
listed pairs and of each grain against each boundary, keyed by grain; :meth:`GrainChange.split`
replaces a grain by pieces; :func:`load` puts the result into the engine: the grains in table
order, a fresh list at the present positions, and every pair of surviving grains with the
spring and record it had (a broken grain's contacts end with it: unrecorded). numpy, and the
engine's fields. cgs units.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tmill.engine.grains import GrainTable
from tmill.engine.prefix import read_prefix, write_prefix
from tmill.engine.state import (
    EV_EN,
    EV_ET,
    EV_FN,
    EV_OVERLAP,
    EV_START,
    EV_VN,
    EV_VT,
    EV_X,
    EV_Y,
)
from tmill.errors import SimulationError
from tmill.frame import DRUM, LIFTER_BASE, WALL_BASE, Collisions

if TYPE_CHECKING:
    from tmill.engine.simulation import Simulation
    from tmill.scene.fragments import Fragments


@dataclass(frozen=True)
class PairValues:
    """Per listed pair (P,): table indices ``a`` < ``b`` and the pair's ``springs`` (P, 2) cm,
    a's relative to b (zeros without history), ``records`` (P, EV_SIZE) (zeros without
    events)."""

    a: np.ndarray
    b: np.ndarray
    springs: np.ndarray
    records: np.ndarray


#: A grain state's pairs where it has none (the pieces, before their first list).
NO_PAIRS = PairValues(a=np.zeros(0, np.int64), b=np.zeros(0, np.int64),
                      springs=np.zeros((0, 2)), records=np.zeros((0, 1)))


@dataclass(frozen=True)
class GrainState:
    """What :func:`load` needs, table order: ``grains``; ``q`` (order, N, 3); ``x_prev`` (N, 2)
    cm; ``pairs``; ``walls`` (N, B, 2) springs and
    ``wall_records`` (N, B, EV_SIZE) against each boundary slot."""

    grains: GrainTable
    q: np.ndarray
    x_prev: np.ndarray
    pairs: PairValues
    walls: np.ndarray
    wall_records: np.ndarray


class GrainChange:
    """The grains of ``sim`` about to change; :meth:`result` after the :meth:`split` calls."""

    def __init__(self, state: GrainState, dt: float) -> None:
        self.state, self.dt = state, dt
        self._removed: list[int] = []
        self._added: list[GrainState] = []

    @classmethod
    def from_sim(cls, sim: Simulation) -> GrainChange:
        return cls(capture(sim), sim.scene.dt)

    def position(self, k: int) -> np.ndarray:
        return self.state.q[0, k, :2].copy()

    def velocity(self, k: int) -> np.ndarray:
        return self.state.q[1, k, :2] / self.dt

    def spin(self, k: int) -> float:
        return float(self.state.q[1, k, 2] / self.dt)

    def split(self, k: int, pieces: Fragments, keep: np.ndarray, ids: np.ndarray) -> None:
        """Grain ``k`` (table row) leaves; the pieces where ``keep`` holds join with ``ids``:
        each moves with its velocity and spin, keeps the parent's higher derivatives (its
        rigid-body acceleration) and the parent's angle; its radius is the one it was placed
        at."""
        s = self.state
        self._removed.append(int(k))
        m = int(keep.sum())
        q = np.repeat(s.q[:, k: k + 1], m, axis=1)
        q[0, :, :2] = pieces.positions[keep]
        q[1, :, :2] = pieces.velocities[keep] * self.dt
        q[1, :, 2] = pieces.spins[keep] * self.dt
        g = s.grains
        table = GrainTable(ids=np.asarray(ids, dtype=np.int64),
                           radius=pieces.placed_radius[keep],
                           mass=pieces.mass[keep], inertia=pieces.inertia[keep],
                           species=np.full(m, g.species[k], dtype=np.int32),
                           strength=np.full(m, np.nan))
        nb = s.walls.shape[1]
        self._added.append(GrainState(
            grains=table, q=q, x_prev=pieces.positions[keep].copy(),
            pairs=NO_PAIRS,
            walls=np.zeros((m, nb, 2)),
            wall_records=np.zeros((m, nb, s.wall_records.shape[2]))))

    def ended(self, rows: np.ndarray, step: int, codes: np.ndarray) -> Collisions:
        """The contacts the grains of ``rows`` (table rows, about to break) have open, as events
        that end at ``step`` (by table row; partner walls by ``codes`` (N, B), each boundary
        slot's partner code), sorted by (i, j)."""
        s = self.state
        gone = np.zeros(len(s.grains), dtype=bool)
        gone[rows] = True
        p = s.pairs
        pick = (gone[p.a] | gone[p.b]) & (p.records[:, EV_START] > 0.0)
        wall_rows, slots = np.nonzero(gone[:, None] & (s.wall_records[:, :, EV_START] > 0.0))
        i = np.concatenate([p.a[pick], wall_rows])
        j = np.concatenate([p.b[pick], codes[wall_rows, slots]])
        rec = np.concatenate([p.records[pick], s.wall_records[wall_rows, slots]])
        order = np.lexsort((j, i))
        i, j, rec = i[order], j[order], rec[order]
        fields = {"vn": EV_VN, "vt": EV_VT, "x": EV_X, "y": EV_Y, "overlap": EV_OVERLAP,
                  "fn": EV_FN, "e_n": EV_EN, "e_t": EV_ET}
        return Collisions(i=i.astype(np.int32), j=j.astype(np.int32),
                          start=(rec[:, EV_START] - 1.0).astype(np.int64),
                          end=np.full(len(i), step, dtype=np.int64),
                          **{name: rec[:, c].copy() for name, c in fields.items()})

    def result(self, strength: Callable[[GrainTable], np.ndarray] | None = None) -> GrainState:
        """The grains after the splits: the survivors in their order, then the pieces, given
        their fracture energies by ``strength`` (the impact criterion; else NaN)."""
        s = self.state
        n = len(s.grains)
        keep = np.ones(n, dtype=bool)
        keep[self._removed] = False
        new_index = np.cumsum(keep) - 1
        both = keep[s.pairs.a] & keep[s.pairs.b]
        pairs = PairValues(a=new_index[s.pairs.a[both]], b=new_index[s.pairs.b[both]],
                           springs=s.pairs.springs[both], records=s.pairs.records[both])
        grains = s.grains.take(keep)
        for part in self._added:
            table = part.grains
            if strength is not None:
                table = table.with_strength(strength(table))
            grains = grains.append(table)
        parts = self._added
        return GrainState(
            grains=grains,
            q=np.concatenate([s.q[:, keep]] + [p.q for p in parts], axis=1),
            x_prev=np.concatenate([s.x_prev[keep]] + [p.x_prev for p in parts]),
            pairs=pairs,
            walls=np.concatenate([s.walls[keep]] + [p.walls for p in parts]),
            wall_records=np.concatenate([s.wall_records[keep]]
                                        + [p.wall_records for p in parts]))


def boundary_codes(sim: Simulation, position: np.ndarray) -> np.ndarray:
    """(N, B) int: the partner code (tmill.frame) of each grain's boundary slots — the shell's
    slots the drum, then the straight walls, then the lifter bar nearest the grain's angle
    (the bars' own rule, boundaries/lifters.py) — for grains at ``position`` (N, 2) cm."""
    spec = sim.spec
    nb = max(1, spec.n_boundaries)
    codes = np.full((len(position), nb), DRUM, dtype=np.int64)
    for k in range(len(spec.walls)):
        codes[:, spec.drum_slots + k] = WALL_BASE - k
    if spec.has_lifters:
        spacing = 2.0 * np.pi / spec.lifter_count
        theta = sim.scene.schedule.drum_angle(sim.step)
        phi = np.arctan2(position[:, 1], position[:, 0]) - theta - spec.lifter_centre
        bar = np.floor(phi / spacing + 0.5).astype(np.int64) % spec.lifter_count
        codes[:, nb - 1] = LIFTER_BASE - bar
    return codes


def capture(sim: Simulation) -> GrainState:
    """The state of ``sim``'s grains in table order, its listed pairs keyed by grain."""
    st, spec, n = sim._st, sim.spec, sim.n
    order = sim._in_scene_order
    slots = sim._slots()
    start = st.nb_start.to_numpy()[: n + 1]
    length = int(start[-1])
    owner = slots[np.repeat(np.arange(n), np.diff(start))]
    partner = slots[read_prefix(st.nb_list, length)]
    flip = owner > partner
    springs = read_prefix(st.nb_hist, length) if spec.history else np.zeros((length, 2))
    springs = np.where(flip[:, None], -springs, springs)  # as the lower index's
    records = read_prefix(st.nb_event, length) if spec.collisions else np.zeros((length, 1))
    nb = max(1, spec.n_boundaries)
    walls = order(st.wall_hist.to_numpy()) if spec.history else np.zeros((n, nb, 2))
    wall_records = (order(st.wall_event.to_numpy()) if spec.collisions
                    else np.zeros((n, nb, 1)))
    return GrainState(
        grains=sim.grains, q=order(st.q.to_numpy(), axis=1), x_prev=order(st.x_prev.to_numpy()),
        pairs=PairValues(a=np.minimum(owner, partner), b=np.maximum(owner, partner),
                         springs=springs, records=records),
        walls=walls, wall_records=wall_records)


def load(sim: Simulation, new: GrainState) -> None:
    """Continue ``sim`` with the grains of ``new`` (see the module docstring)."""
    n, cap = len(new.grains), sim.spec.n
    if n > cap:
        raise SimulationError(
            f"the pieces outgrew the engine's {cap} grain slots at step {sim.step}; raise "
            f"breakage.capacity above {sim.scene.breakage.capacity:g}", sim.step, -1,
            sim.scene.dt)
    sim.grains = new.grains
    st, spec = sim._st, sim.spec
    g = new.grains
    st.load_grains(g.radius, g.mass, g.inertia, g.species)
    # An empty old list: the build then carries nothing over from the previous grains (their
    # springs and records are set from ``new`` below).
    st.nb_start.fill(0)
    st.x_prev.from_numpy(sim._pad(new.x_prev))
    st.q.from_numpy(sim._pad(new.q, axis=1))
    sim._k.rebuild()
    sim._check_fault()
    slots = sim._slots()
    start = st.nb_start.to_numpy()[: n + 1]
    length = int(start[-1])
    owner = slots[np.repeat(np.arange(n), np.diff(start))]
    partner = slots[read_prefix(st.nb_list, length)]
    found, at = _find(new.pairs, owner, partner, n)
    if spec.history:
        h = _carried(new.pairs.springs, found, at)
        h = np.where((owner > partner)[:, None], -h, h)  # the slot's owner's relative
        write_prefix(st.nb_hist, h)
        st.wall_hist.from_numpy(sim._pad(new.walls[slots]))
    if spec.collisions:
        write_prefix(st.nb_event, _carried(new.pairs.records, found, at))
        st.wall_event.from_numpy(sim._pad(new.wall_records[slots]))


def _carried(values: np.ndarray, found: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Per listed slot: the pair's row of ``values`` where it had one, else zeros."""
    out = np.zeros((len(found), values.shape[1]))
    out[found] = values[at[found]]
    return out


def _find(pairs: PairValues, owner: np.ndarray, partner: np.ndarray,
          n: int) -> tuple[np.ndarray, np.ndarray]:
    """For each listed (owner, partner): whether ``pairs`` has it, and its row there."""
    want = np.minimum(owner, partner).astype(np.int64) * n + np.maximum(owner, partner)
    if len(pairs.a) == 0:
        return np.zeros(len(want), dtype=bool), np.zeros(len(want), dtype=np.int64)
    keys = pairs.a.astype(np.int64) * n + pairs.b
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    pos = np.minimum(np.searchsorted(sorted_keys, want), len(keys) - 1)
    return sorted_keys[pos] == want, order[pos]
