"""Neighbour search in numpy (no Taichi): for input validation, analysis and as a test reference.

A cell grid with a half stencil, fully vectorised: O(N) for bounded size ratios.
"""

from __future__ import annotations

import numpy as np

_HALF_STENCIL = ((0, 0), (1, -1), (1, 0), (1, 1), (0, 1))


def pairs_within(
    position: np.ndarray, radius: np.ndarray, extra: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All pairs i < j with |r_i − r_j| < R_i + R_j + extra.

    ``position`` (N, 2) cm, ``radius`` (N,) cm. Returns ``(i, j, distance)``, each (M,), sorted by
    (i, j).
    """
    pos = np.asarray(position, dtype=np.float64)
    rad = np.asarray(radius, dtype=np.float64)
    n = len(rad)
    cell = 2.0 * float(rad.max()) + float(extra) if n else 0.0
    if n < 2 or cell <= 0.0:
        e = np.zeros(0, dtype=np.int64)
        return e, e.copy(), np.zeros(0)
    c = np.floor((pos - pos.min(axis=0)) / cell).astype(np.int64)
    c[:, 1] += 1  # room for dy = -1 without wrapping into the previous column
    ncy = int(c[:, 1].max()) + 2
    key = c[:, 0] * ncy + c[:, 1]
    order = np.argsort(key, kind="stable")
    skey = key[order]
    ii, jj = [], []
    for dx, dy in _HALF_STENCIL:
        nkey = (c[:, 0] + dx) * ncy + (c[:, 1] + dy)
        lo = np.searchsorted(skey, nkey, side="left")
        hi = np.searchsorted(skey, nkey, side="right")
        counts = hi - lo
        total = int(counts.sum())
        if total == 0:
            continue
        i = np.repeat(np.arange(n), counts)
        first = np.repeat(lo, counts)
        within = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
        j = order[first + within]
        keep = j != i if (dx, dy) != (0, 0) else j > i
        ii.append(i[keep])
        jj.append(j[keep])
    i = np.concatenate(ii)
    j = np.concatenate(jj)
    a, b = np.minimum(i, j), np.maximum(i, j)
    d = np.hypot(*(pos[a] - pos[b]).T)
    keep = d < rad[a] + rad[b] + extra
    a, b, d = a[keep], b[keep], d[keep]
    s = np.lexsort((b, a))
    return a[s], b[s], d[s]
