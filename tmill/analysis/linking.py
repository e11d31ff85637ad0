"""Which contacts of strong grains become chain bonds: the alignment test of the paper's
condition (3) under each reading, and the maximal bond set (``ChainRule.linking="maximal"``).

numpy and plain Python; :mod:`tmill.analysis.chains` applies them. Directions are unit vectors
(dimensionless); an undefined direction (coincident centres) is NaN and is never aligned.
"""

from __future__ import annotations

import numpy as np

__all__ = ["aligned", "maximal_bonds", "pair_score"]


def pair_score(ux_p: np.ndarray, uy_p: np.ndarray, ux_q: np.ndarray, uy_q: np.ndarray,
               alignment: float, criterion: str) -> tuple[np.ndarray, np.ndarray]:
    """For grain k and two partners p, q (unit vectors u_kp, u_kq): the score of the pair
    (smaller is better aligned) and whether the criterion accepts it, elementwise.

    ``"collinear"``: u_kp·u_kq ≤ −a, scored by the dot; ``"printed"``: |u_kp·u_kq| < a, scored
    by |dot|; ``"cross"``: |u_kp × u_kq| < a, scored by |cross| = |sin θ|.
    """
    if criterion == "cross":
        score = np.abs(ux_p * uy_q - uy_p * ux_q)
        return score, score < alignment
    dot = ux_p * ux_q + uy_p * uy_q
    if criterion == "collinear":
        return dot, dot <= -alignment
    score = np.abs(dot)
    return score, score < alignment


def aligned(u: tuple[float, float], v: tuple[float, float], alignment: float,
            criterion: str) -> bool:
    """:func:`pair_score`'s test for one pair of unit vectors (plain floats, for the loop of
    :func:`maximal_bonds`)."""
    if criterion == "cross":
        return abs(u[0] * v[1] - u[1] * v[0]) < alignment
    dot = u[0] * v[0] + u[1] * v[1]
    return dot <= -alignment if criterion == "collinear" else abs(dot) < alignment


def maximal_bonds(pos: np.ndarray, pressure: np.ndarray, a: np.ndarray, b: np.ndarray,
                  w: np.ndarray | None, alignment: float,
                  criterion: str) -> tuple[np.ndarray, np.ndarray]:
    """A maximal set of chain bonds among the strong pairs (a, b), a < b, one row each.

    Pairs are taken strongest first — by F_N ``w`` (dyn) when given, else by the smaller of the
    two pressures (dyn); ties by (a, b) — and a pair becomes a bond when both grains can take it:
    a grain with no bond yet always can, a grain with one bond can if the new bond and the old
    one pass the alignment test at it, a grain with two bonds cannot. Every grain then has at
    most two bonds, aligned when two (condition 3), and no pair left out can be added without
    breaking that: the set is maximal (not necessarily the largest). Returns the bonds (B, 2)
    sorted, and each grain's (up to two) bond partners (N, 2), −1 for none.
    """
    n = pressure.shape[0]
    links = np.full((n, 2), -1, dtype=np.int64)
    if a.shape[0] == 0:
        return np.zeros((0, 2), dtype=np.int64), links
    strength = w if w is not None else np.minimum(pressure[a], pressure[b])
    strength = np.where(np.isnan(strength), -np.inf, strength)
    order = np.lexsort((b, a, -strength))
    d = pos[b] - pos[a]
    dist = np.hypot(d[:, 0], d[:, 1])
    dist[dist == 0.0] = np.nan  # no direction: never aligned (a first bond is still allowed)
    ux, uy = (d[:, 0] / dist).tolist(), (d[:, 1] / dist).tolist()
    # Plain Python lists: the greedy pass is sequential, and list indexing is ~10× faster than
    # numpy scalar indexing.
    first: list[tuple[float, float] | None] = [None] * n  # direction of a grain's first bond
    degree = [0] * n
    chosen = []
    for e in order.tolist():
        i, j = int(a[e]), int(b[e])
        u = (ux[e], uy[e])  # from i to j
        v = (-u[0], -u[1])  # from j to i
        if not (_takes(first[i], degree[i], u, alignment, criterion)
                and _takes(first[j], degree[j], v, alignment, criterion)):
            continue
        for k, direction in ((i, u), (j, v)):
            links[k, degree[k]] = j if k == i else i
            first[k] = direction if degree[k] == 0 else first[k]
            degree[k] += 1
        chosen.append(e)
    sel = np.asarray(chosen, dtype=np.int64)
    bonds = np.stack([a[sel], b[sel]], axis=1)
    return bonds[np.lexsort((bonds[:, 1], bonds[:, 0]))], links


def _takes(first: tuple[float, float] | None, degree: int, new: tuple[float, float],
           alignment: float, criterion: str) -> bool:
    """Can a grain with ``degree`` bonds (the first along ``first``) take one along ``new``?"""
    if degree == 0:
        return True
    # A NaN direction fails every comparison of the test, so it never takes a second bond.
    return degree == 1 and first is not None and aligned(first, new, alignment, criterion)
