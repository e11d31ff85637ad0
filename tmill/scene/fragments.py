"""Fragment placement: a broken disc becomes K pieces inside its own outline (numpy only).

A parent grain (centre X, velocity V, spin ω, radius R, mass M, moment of inertia I; cm, g, s)
breaks into pieces of mass fractions f_k (Σ f_k = 1):

- mass m_k = M f_k, the last one M − Σ_{k<K} m_k (so that Σ m_k = M to round-off), unless that
  would not be positive (then M f_K);
- full radius r_k = R √f_k: the pieces together have the parent's area (2D discs);
- moment of inertia I_k = I f_k (r_k/R)² = I f_k²: the parent's shape factor I/(M R²)
  (½ for a disc, ⅖ for a sphere) kept for every piece.

Discs cannot tile a disc, so the pieces are placed at a reduced radius s·r_k, one factor
s ≤ 1 for all, with centres x_k inside the parent such that the reduced pieces neither overlap
each other nor leave the parent's disc, and their centre of mass is X. The engine keeps them
at that size (``placed_radius``): growing to r_k would have to push a jammed bed apart.

**Arrangement** (:func:`arrangement`, cached per fractions tuple, deterministic): for the unit
disc, maximise s(c) = min( min_{i<j} |c_i − c_j| / (r_i + r_j), min_k (1 − |c_k|) / r_k, 1 )
over centres c with Σ f_k c_k = 0. Each start (two patterns — every piece on one ring, at
angles in proportion to their radii; the largest piece at the centre and the others on a
ring — then :data:`RANDOM_STARTS` uniform random ones from a fixed-seed generator) is
improved by bisection on s: at a trial s the centres are relaxed by projected gradient descent
on the overlap energy ½Σ(overlap)² + ½Σ(protrusion)² (each overlapping pair pushed apart by half
its overlap, each protruding piece pulled back inside, then the centres shifted so that their
centre of mass is 0), warm-started from the last arrangement that fitted; the trial s is kept
if the relaxation removes every overlap (to 1e-7 s), else lowered. The best start wins, and s
is taken 1e-9 below the arrangement's exact s(c). For k ≤ 8 equal pieces this reaches the
known optimal packings of k equal circles in a circle (s·r_k = 0.5, 0.4641, 0.4142, 0.3702,
0.3333, 0.3333, 0.3026 for k = 2 … 8) to 1e-4; for larger k it falls a few per cent short
(about 1 % at k = 12, 6 % at 16).

**An event** (:func:`place_fragments`): the unit arrangement is turned by one random angle
(``rng.random()``, so the same generator state gives bitwise the same placement), scaled by R
and shifted so that Σ m_k d_k = 0 for the offsets d_k = x_k − X; then x_k = X + d_k. Each piece
moves with the parent's rigid-body velocity at its centre, v_k = V + ω ẑ × d_k, so
Σ m_k v_k = M V; all pieces spin at one ω' that keeps the angular momentum about X:
ω' Σ I_k + ω Σ m_k |d_k|² = I ω. (When Σ m_k |d_k|² > I, as for many pieces of a sphere-model
grain, ω' turns against ω.) The kinetic energy this adds (:func:`kinetic_energy_change`) is
reported by the engine.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "RANDOM_STARTS", "Fragments", "arrangement", "equal_fractions", "kinetic_energy_change",
    "normalised", "piece_masses", "place_fragments", "placement_factor",
]

#: Random starts of the arrangement search, after the two patterns.
RANDOM_STARTS = 4
#: Seed of the random starts: the arrangement is a function of the fractions alone.
_SEED = 20240229
#: The arrangement's s is taken this far (relative) below its exact s(c), so that round-off in
#: turning, scaling and shifting it cannot make pieces overlap or stick out.
_MARGIN = 1e-9
_TOL = 1e-7  # relaxation: largest overlap left, relative to s
_BISECT = 1e-5  # bisection on s: relative width at which it stops


@dataclass(frozen=True)
class Fragments:
    """The K pieces of one broken grain (cgs).

    ``positions`` (K, 2) cm, ``velocities`` (K, 2) cm/s, ``spins`` (K,) rad/s (one value,
    ω'), ``radius`` (K,) cm the full radii R√f_k, ``placed_radius`` (K,) cm = ``factor`` ×
    ``radius`` (the size they are placed at), ``mass`` (K,) g, ``inertia`` (K,) g cm²;
    ``factor`` s ≤ 1.
    """

    positions: np.ndarray
    velocities: np.ndarray
    spins: np.ndarray
    radius: np.ndarray
    placed_radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    factor: float

    def __len__(self) -> int:
        return int(self.mass.shape[0])


def normalised(fractions: Sequence[float]) -> tuple[float, ...]:
    """``fractions`` divided by their sum, the last one then set to 1 − the sum of the others
    (left to right), so that ``sum(result) == 1.0`` exactly; raises ValueError unless every
    fraction is finite and > 0."""
    f = [float(x) for x in fractions]
    if not f or not all(math.isfinite(x) and x > 0.0 for x in f):
        raise ValueError(f"mass fractions must be finite and > 0, got {fractions!r}")
    total = sum(f)
    f = [x / total for x in f]
    last = 1.0 - sum(f[:-1])
    if len(f) > 1 and last > 0.0:
        f[-1] = last
    return tuple(f)


def equal_fractions(k: int) -> tuple[float, ...]:
    """k equal mass fractions (1/k, …), :func:`normalised`."""
    return normalised([1.0 / k] * k)


def piece_masses(mass: float, fractions: Sequence[float]) -> np.ndarray:
    """(K,) g: M f_k, the last M − Σ_{k<K} m_k when that is positive (Σ m_k = M to
    round-off)."""
    m = float(mass) * np.asarray(fractions, dtype=np.float64)
    last = float(mass) - float(np.sum(m[:-1]))
    if m.size > 1 and last > 0.0:
        m[-1] = last
    return m


def _s_of(c: np.ndarray, r: np.ndarray) -> float:
    """s(c) of unit-disc centres ``c`` (K, 2) and full radii ``r`` (K,): the largest factor at
    which the pieces neither overlap nor leave the disc (capped at 1)."""
    k = r.shape[0]
    cont = float(np.min((1.0 - np.sqrt(np.sum(c * c, axis=1))) / r))
    if k < 2:
        return min(1.0, cont)
    iu = np.triu_indices(k, 1)
    d = np.sqrt(np.sum((c[:, None, :] - c[None, :, :]) ** 2, axis=-1))[iu]
    return min(1.0, cont, float(np.min(d / (r[:, None] + r[None, :])[iu])))


def _relax(c: np.ndarray, r: np.ndarray, f: np.ndarray, s: float,
           iters: int = 800) -> tuple[np.ndarray, bool]:
    """Relax centres ``c`` (K, 2) until the pieces at s·r fit (True) or progress stalls (fewer
    than 30 % off the worst overlap per 25 iterations) or ``iters`` run out (False). Each
    iteration pushes overlapping pairs apart by half their overlap, pulls protruding pieces
    inside and keeps Σ f_k c_k = 0."""
    k = r.shape[0]
    need = s * (r[:, None] + r[None, :])
    np.fill_diagonal(need, 0.0)
    eye = np.eye(k)
    prev = math.inf
    for it in range(iters):
        diff = c[:, None, :] - c[None, :, :]
        dist = np.sqrt(np.sum(diff * diff, axis=-1)) + eye
        over = np.maximum(need - dist, 0.0)
        rad = np.sqrt(np.sum(c * c, axis=1))
        out = np.maximum(rad + s * r - 1.0, 0.0)
        worst = max(float(over.max()), float(out.max()))
        if worst < _TOL * s:
            return c, True
        if it % 25 == 0:
            if worst > 0.7 * prev:
                return c, False
            prev = worst
        move = 0.5 * np.sum((over / dist)[:, :, None] * diff, axis=1)
        move -= (out / np.maximum(rad, 1e-300))[:, None] * c
        c = c + move
        c = c - f @ c
    return c, False


def _starts(f: np.ndarray, r: np.ndarray) -> list[np.ndarray]:
    """Start centres (K, 2) each: one ring; the largest piece at the centre and a ring; then
    :data:`RANDOM_STARTS` uniform in the disc of radius 0.6 (seeded)."""
    k = r.shape[0]
    order = np.argsort(-r, kind="stable")

    def ring(members: np.ndarray) -> np.ndarray:
        rr = r[members]
        ang = 2.0 * np.pi * (np.cumsum(rr) - 0.5 * rr) / rr.sum()
        c = np.zeros((k, 2))
        c[members] = (1.0 - 0.5 * rr.max()) * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        return c

    out = [ring(order)]
    if k >= 3:
        out.append(ring(order[1:]))
    rng = np.random.default_rng(_SEED)
    for _ in range(RANDOM_STARTS):
        rho, th = 0.6 * np.sqrt(rng.random(k)), 2.0 * np.pi * rng.random(k)
        out.append(rho[:, None] * np.stack([np.cos(th), np.sin(th)], axis=1))
    return out


def _improve(c: np.ndarray, r: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, float]:
    """Bisection on s from start ``c``: the best centres found and their exact s(c)."""
    c = c - f @ c
    best, best_s = c, _s_of(c, r)
    lo, hi = max(best_s, 1e-6), 1.0
    while hi - lo > _BISECT * lo:
        mid = 0.5 * (lo + hi)
        trial, ok = _relax(c, r, f, mid)
        if not ok:
            hi = mid
            continue
        lo, c = mid, trial
        s = _s_of(trial, r)
        if s > best_s:
            best, best_s = trial, s
    return best, best_s


@functools.lru_cache(maxsize=256)
def _cached(fractions: tuple[float, ...]) -> tuple[np.ndarray, float]:
    f = np.asarray(fractions, dtype=np.float64)
    r = np.sqrt(f)
    if f.size == 1:
        best, s = np.zeros((1, 2)), 1.0
    else:
        best, s = None, -1.0
        for start in _starts(f, r):
            c, sc = _improve(start, r, f)
            if sc > s:
                best, s = c, sc
    best = np.array(best, dtype=np.float64)
    best.setflags(write=False)
    return best, (1.0 if f.size == 1 else min(1.0, s * (1.0 - _MARGIN)))


def arrangement(fractions: Sequence[float]) -> tuple[np.ndarray, float]:
    """The unit-disc arrangement of pieces of mass ``fractions`` (each > 0, summing to 1):
    (centres (K, 2), read-only, with Σ f_k c_k = 0; s). Pieces of radius s√f_k at those
    centres neither overlap nor leave the unit disc. Deterministic and cached per tuple."""
    return _cached(tuple(float(x) for x in fractions))


def placement_factor(fractions: Sequence[float]) -> float:
    """s, the factor on the pieces' radii at which :func:`place_fragments` places pieces of
    mass ``fractions`` (any parent radius: s does not depend on it)."""
    return arrangement(fractions)[1]


def place_fragments(position: Sequence[float], velocity: Sequence[float], spin: float,
                    radius: float, mass: float, inertia: float, fractions: Sequence[float],
                    rng: np.random.Generator) -> Fragments:
    """The pieces of a parent at ``position`` X (2,) cm with ``velocity`` V (2,) cm/s,
    ``spin`` ω rad/s, ``radius`` R cm, ``mass`` M g and ``inertia`` I g cm², broken into
    pieces of mass ``fractions`` (K,) (> 0, summing to 1 within 1e-9; see :func:`normalised`).
    One draw from ``rng`` (the arrangement's angle). The module docstring gives the rules."""
    f = np.asarray(fractions, dtype=np.float64)
    if f.ndim != 1 or f.size == 0 or not np.all(f > 0.0) or abs(float(f.sum()) - 1.0) > 1e-9:
        raise ValueError(f"fractions must be > 0 and sum to 1, got {fractions!r}")
    centres, s = arrangement(tuple(f.tolist()))
    x0 = np.asarray(position, dtype=np.float64)
    v0 = np.asarray(velocity, dtype=np.float64)
    big_r, big_m, big_i, w = float(radius), float(mass), float(inertia), float(spin)
    theta = 2.0 * math.pi * float(rng.random())
    ct, st = math.cos(theta), math.sin(theta)
    rot = np.array([[ct, -st], [st, ct]])
    m = piece_masses(big_m, f)
    d = big_r * (centres @ rot.T)
    d = d - (m @ d) / float(m.sum())
    fit = _s_of(d / big_r, np.sqrt(f))  # the turned and shifted arrangement, rechecked
    if fit < s:
        s = fit * (1.0 - 1e-12)
    r = big_r * np.sqrt(f)
    inertia_k = big_i * f * f
    orbital = float(np.sum(m * np.sum(d * d, axis=1)))
    w_new = w * (big_i - orbital) / float(inertia_k.sum())
    v = v0 + w * np.stack([-d[:, 1], d[:, 0]], axis=1)
    return Fragments(positions=x0 + d, velocities=v, spins=np.full(f.size, w_new), radius=r,
                     placed_radius=s * r, mass=m, inertia=inertia_k, factor=float(s))


def kinetic_energy_change(velocity: Sequence[float], spin: float, mass: float, inertia: float,
                          pieces: Fragments) -> float:
    """The kinetic energy (erg) of ``pieces`` minus their parent's (``velocity`` V (2,) cm/s,
    ``spin`` ω rad/s, ``mass`` M g, ``inertia`` I g cm²), translational and rotational, summed
    about V to avoid cancelling ½MV²."""
    v0 = np.asarray(velocity, dtype=np.float64)
    u = pieces.velocities - v0
    m = pieces.mass
    trans = float(v0 @ (m @ u)) + 0.5 * float(np.sum(m * np.sum(u * u, axis=1)))
    trans += 0.5 * (float(m.sum()) - float(mass)) * float(v0 @ v0)
    rot = 0.5 * float(np.sum(pieces.inertia * pieces.spins**2)) - 0.5 * float(inertia) * spin**2
    return trans + rot
