"""A synthetic run whose grains break (a variable number of grains), written with RunWriter
directly (imported as ``from variable_helpers import ...``; no engine).

Six initial grains, ids 0..5, five frames 10 steps apart. Grain 2 breaks before frame 1 into
6, 7 and a fine; before frame 2 grain 6 into 8, 9 and grain 0 into 10, 11, 12 (the width grows
from 7 to 10); nothing before frame 3; before frame 4 grain 9 into 13 and a fine, grain 11 into
14, 15 and, in the same interval, piece 14 into 16, 17 (14 never appears in a frame). A piece is
drawn at 0.6 of its full size in the first frame it appears in (growing into place).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from helpers import scene, species_tables
from tmill.frame import Breakages, Collisions, Contacts, Frame
from tmill.io.runfile import RunMeta, RunWriter
from tmill.scene import resolve

DENSITY = 2.5
DT = 0.001
EVERY = 10
R0 = np.array([0.30, 0.28, 0.32, 0.26, 0.30, 0.29])
SPECIES0 = np.array([1, 1, 0, 1, 0, 0], dtype=np.int32)
#: Per frame: the events since the previous frame, (parent, [(piece id, full radius), ...]),
#: a piece id −1 being a fine.
EVENTS: list[list[tuple[int, list[tuple[int, float]]]]] = [
    [],
    [(2, [(6, 0.22), (7, 0.20), (-1, 0.05)])],
    [(6, [(8, 0.15), (9, 0.14)]), (0, [(10, 0.17), (11, 0.16), (12, 0.15)])],
    [],
    [(9, [(13, 0.12), (-1, 0.04)]), (11, [(14, 0.11), (15, 0.10)]),
     (14, [(16, 0.07), (17, 0.06)])],
]
IDS: list[list[int]] = [
    [0, 1, 2, 3, 4, 5],
    [0, 1, 3, 4, 5, 6, 7],
    [1, 3, 4, 5, 7, 8, 9, 10, 11, 12],
    [1, 3, 4, 5, 7, 8, 9, 10, 11, 12],
    [1, 3, 4, 5, 7, 8, 10, 12, 13, 15, 16, 17],
]


def disc(r: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Mass (g) and inertia (g cm²) of discs of radius ``r`` (cm)."""
    m = DENSITY * math.pi * np.asarray(r, dtype=np.float64) ** 2
    return m, 0.5 * m * np.asarray(r, dtype=np.float64) ** 2


def full_radius() -> dict[int, float]:
    """Every id's full radius (cm)."""
    out = {i: float(r) for i, r in enumerate(R0)}
    for events in EVENTS:
        for _, pieces in events:
            out.update({pid: r for pid, r in pieces if pid >= 0})
    return out


def species_of() -> dict[int, int]:
    """Every id's species: a piece's is its parent's."""
    out = {i: int(s) for i, s in enumerate(SPECIES0)}
    for events in EVENTS:
        for parent, pieces in events:
            out.update({pid: out[parent] for pid, _ in pieces if pid >= 0})
    return out


def breakages(k: int) -> Breakages:
    """Frame ``k``'s breakage table."""
    rad = full_radius()
    step, parent, pr, pm, fines, energy = [], [], [], [], [], []
    pe, pid, rr, mm = [], [], [], []
    for e, (par, pieces) in enumerate(EVENTS[k]):
        step.append(EVERY * k - 5)
        parent.append(par)
        pr.append(rad[par])
        pm.append(float(disc(rad[par])[0]))
        fines.append(sum(float(disc(r)[0]) for i, r in pieces if i < 0))
        energy.append(0.01 * (e + 1))
        for i, r in pieces:
            pe.append(e)
            pid.append(i)
            rr.append(r)
            mm.append(float(disc(r)[0]))
    a = np.asarray
    return Breakages(a(step, np.int64), a(parent, np.int64), a(pr, float), a(pm, float),
                     a(fines, float), a(energy, float), a(pe, np.int64), a(pid, np.int64),
                     a(rr, float), a(mm, float))


def fines_mass(k: int) -> float:
    """The fines' mass (g) by frame ``k``."""
    return float(sum(breakages(j).fines_mass.sum() for j in range(k + 1)))


def collisions(k: int, ids: np.ndarray) -> Collisions:
    """Contact events of frame ``k`` between its grains (stable ids) and with the drum."""
    i = np.array([ids[0], ids[-3], ids[-1]], dtype=np.int32)
    j = np.array([ids[-2], ids[-1], -1], dtype=np.int32)
    e = len(i)
    start = np.full(e, EVERY * k - 8, dtype=np.int64)
    z = np.linspace(1.0, 2.0, e)
    return Collisions(i, j, start, start + 3, 10.0 * z, z, -0.5 * z, -3.0 * z / 2, 1e-3 * z,
                      1e3 * z, 1e-2 * z, 1e-3 * z)


@dataclass(frozen=True)
class VariableRun:
    """What :func:`write_variable_run` wrote: the file and the frames as appended."""

    path: Path
    frames: list[Frame]


def make_frame(k: int, with_collisions: bool = False) -> Frame:
    """Frame ``k`` as the engine would hand it to the writer."""
    rng = np.random.default_rng(100 + k)
    ids = np.asarray(IDS[k], dtype=np.int64)
    n = len(ids)
    rad = full_radius()
    newborn = set() if k == 0 else set(ids) - set(IDS[k - 1])
    radius = np.array([rad[i] * (0.6 if i in newborn else 1.0) for i in ids])
    mass, inertia = disc(radius)
    pos = np.stack([-2.0 + 0.62 * np.arange(n), -3.0 + 0.05 * rng.standard_normal(n)], axis=1)
    pairs = np.stack([np.arange(n - 1), np.arange(1, n)], axis=1).astype(np.int32)
    fn = rng.uniform(800.0, 3000.0, n - 1)
    c = Contacts(np.concatenate([pairs[:, 0], [0, n - 1]]).astype(np.int32),
                 np.concatenate([pairs[:, 1], [-1, -1]]).astype(np.int32),
                 np.concatenate([fn, [500.0, 700.0]]), np.zeros(n + 1))
    pressure = np.bincount(c.i, c.fn, n) + np.bincount(c.j[c.j >= 0], c.fn[c.j >= 0], n)
    return Frame(step=EVERY * k, time=EVERY * k * DT, position=pos, radius=radius,
                 pressure=pressure, contacts=c, velocity=rng.normal(0.0, 3.0, (n, 2)),
                 angle=rng.uniform(0.0, 6.0, n), omega=rng.normal(0.0, 2.0, n), mass=mass,
                 inertia=inertia, drum_diameter=8.0, drum_omega=2.0,
                 collisions=collisions(k, ids) if with_collisions else None,
                 dissipated=(0.1 * k, 0.01 * k) if with_collisions else None,
                 open_dissipation=(0.0, 0.0) if with_collisions else None,
                 ids=ids, breakages=breakages(k), fines_mass=fines_mass(k))


def observables(k: int) -> dict[str, float]:
    return {"drum_omega": 2.0, "wall_torque": 100.0 + k, "wall_work": 10.0 * k,
            "kinetic_energy": 5.0 + k}


def writer(path: Path, with_species: bool = False, with_collisions: bool = False,
           drum: bool = True) -> RunWriter:
    """A RunWriter of the synthetic run (no frames yet); ``drum`` False: a scene without one."""
    mass, inertia = disc(R0)
    static = {"radius": R0, "mass": mass, "inertia": inertia}
    tables = None
    if with_species:
        static["species"] = SPECIES0
        tables = species_tables(R0, SPECIES0)
    config = scene(dt=DT, species=tables)
    if not drum:
        config = resolve({"name": "free", "gravity": {"g": 981.0}, "integrator": {"dt": DT},
                          "walls": []})
    return RunWriter(path, RunMeta(scene=config), static=static, collisions=with_collisions,
                     variable=True)


def write_variable_run(path: Path, frames: int = 5, with_species: bool = False,
                       with_collisions: bool = False, status: str = "complete",
                       drum: bool = True) -> VariableRun:
    """Write frames 0..``frames``−1 of the synthetic run to ``path``."""
    written = [make_frame(k, with_collisions) for k in range(frames)]
    w = writer(path, with_species, with_collisions, drum)
    for k, fr in enumerate(written):
        w.append(fr, observables(k))
    w.close(status)
    return VariableRun(Path(path), written)
