"""Force-chain labelling (Buchholtz & Pöschel 1997, three rules; docs/analysis.md gives the rule).

numpy only. The rule, for a frame with pressures P (N,) and grain–grain contacts (M, 2):

1. strong grains S = {i : P_i > threshold};
2. every strong grain k looks at its strong contact partners. Among all pairs (i, j) of them it
   takes the pair that satisfies the alignment criterion best — ``"collinear"`` (default): the most
   nearly opposite pair, accepted if u_ki·u_kj ≤ −alignment; ``"printed"`` (the paper's literal
   inequality): the most nearly perpendicular pair, accepted if |u_ki·u_kj| < alignment;
   ``"cross"``: the pair of smallest |u_ki × u_kj|, accepted if it is < alignment. If a pair
   is accepted k *links* to i and j; otherwise k links to its single strongest strong partner;
3. a contact is a chain *bond* only if both grains link to each other, so no grain has more than two
   bonds and a grain with two bonds satisfies the alignment criterion with them;
4. chains are the connected components of the bond graph (union-find) with at least 2 grains;
5. labels are canonical: largest chain first, ties by smallest grain index; −1 for no chain.

"Strongest" means the largest contact normal force F_N when ``fn`` is given, else the largest
partner pressure P_j. Exact ties (in score or strength) go to the smallest partner index.
With ``linking="maximal"`` rules 2–3 are replaced by a maximal set of bonds
(:func:`tmill.analysis.linking.maximal_bonds`); rules 1, 4 and 5 stay.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from tmill.analysis.linking import maximal_bonds, pair_score
from tmill.analysis.rule import CRITERIA, LINKINGS, PAPER_RULE, ChainRule, Criterion, Linking

if TYPE_CHECKING:  # pragma: no cover
    from tmill.frame import Frame

__all__ = ["CRITERIA", "LINKINGS", "PAPER_RULE", "ChainRule", "ForceChains", "connected_components",
           "label_chains"]


def connected_components(n: int, edges: np.ndarray) -> np.ndarray:
    """Union-find over ``n`` nodes joined by ``edges`` (B, 2) int; returns roots (n,) int64.

    The root of every node is the smallest node index of its connected component. Vectorised
    union-find (Shiloach–Vishkin style): each round *unions* every edge whose endpoints have
    different roots by hooking the larger root under the smaller one (``np.minimum.at``, so
    concurrent hooks onto one root keep the smallest), then *compresses paths* fully by pointer
    jumping (parent ← parent[parent] until stable). Roots only ever decrease, so no cycles form;
    a round merges every root that has a smaller neighbouring root, so the number of rounds is
    logarithmic in the component size. Result: exactly the connected components.
    """
    parent = np.arange(n, dtype=np.int64)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if edges.shape[0] == 0:
        return parent
    a, b = edges[:, 0], edges[:, 1]
    while True:
        ra, rb = parent[a], parent[b]
        differ = ra != rb
        if not differ.any():
            return parent
        lo = np.minimum(ra[differ], rb[differ])
        hi = np.maximum(ra[differ], rb[differ])
        np.minimum.at(parent, hi, lo)
        while True:  # path compression: every node points straight at its root afterwards
            grand = parent[parent]
            if np.array_equal(grand, parent):
                break
            parent = grand


def _check_inputs(
    position: np.ndarray,
    radius: np.ndarray,
    pressure: np.ndarray,
    pairs: np.ndarray,
    fn: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    pos = np.asarray(position, dtype=np.float64)
    rad = np.asarray(radius, dtype=np.float64)
    p = np.asarray(pressure, dtype=np.float64)
    n = p.shape[0] if p.ndim == 1 else -1
    if pos.shape != (n, 2) or rad.shape != (n,) or p.ndim != 1:
        raise ValueError(
            f"position must be (N, 2), radius and pressure (N,); got {pos.shape}, {rad.shape}, "
            f"{p.shape}"
        )
    pr = np.asarray(pairs)
    if pr.size == 0:
        pr = np.zeros((0, 2), dtype=np.int64)
    if pr.ndim != 2 or pr.shape[1] != 2 or not np.issubdtype(pr.dtype, np.integer):
        raise ValueError(f"pairs must be an (M, 2) integer array, got {pr.shape} {pr.dtype}")
    pr = pr.astype(np.int64, copy=False)
    if pr.shape[0] and (pr.min() < 0 or pr.max() >= n):
        raise ValueError(
            "pairs must index grains 0..N-1 (drop wall contacts first: Contacts.grain_pairs())"
        )
    f = None
    if fn is not None:
        f = np.asarray(fn, dtype=np.float64)
        if f.shape != (pr.shape[0],):
            raise ValueError(f"fn must be (M,) like pairs, got {f.shape} for {pr.shape[0]} pairs")
    return pos, rad, p, pr, f


class _Partners(NamedTuple):
    """Each strong grain's strong partners as rows of a padded table (rows = grains with at
    least one strong partner, columns in increasing partner index, padding −1 / −inf / 0)."""

    rows: np.ndarray  # (R,) grain index of each row
    deg: np.ndarray  # (N,) number of strong partners of each grain
    partner: np.ndarray  # (R, W) partner index
    strength: np.ndarray  # (R, W) F_N (dyn) or partner pressure (dyn) deciding "strongest"
    ux: np.ndarray  # (R, W) unit vector to the partner, x
    uy: np.ndarray  # (R, W) unit vector to the partner, y


def _strong_pairs(
    pressure: np.ndarray, pairs: np.ndarray, fn: np.ndarray | None, threshold: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Contacts between two strong grains, one row per pair (a < b), with their F_N if given."""
    n = pressure.shape[0]
    strong = pressure > threshold  # NaN pressure is never strong
    a = np.minimum(pairs[:, 0], pairs[:, 1])
    b = np.maximum(pairs[:, 0], pairs[:, 1])
    keep = (a != b) & strong[a] & strong[b]
    a, b = a[keep], b[keep]
    w = fn[keep] if fn is not None else None
    if a.shape[0] == 0:
        return a, b, w
    # Duplicate contacts would create fake pairs at dot = +1; keep one row per pair (largest F_N).
    key = a * n + b
    order = np.lexsort((-w, key)) if w is not None else np.argsort(key, kind="stable")
    key = key[order]
    first = np.ones(key.shape[0], dtype=bool)
    first[1:] = key[1:] != key[:-1]
    sel = order[first]
    return a[sel], b[sel], (w[sel] if w is not None else None)


def _partner_table(
    pos: np.ndarray, pressure: np.ndarray, a: np.ndarray, b: np.ndarray, w: np.ndarray | None
) -> _Partners:
    """The padded partner table of the strong pairs (a, b) with F_N ``w`` (or None)."""
    n = pressure.shape[0]
    # Directed strong edges k -> partner, grouped by k with partners in increasing index order, so
    # that argmin/argmax "first occurrence" breaks exact ties towards the smallest partner index.
    src = np.concatenate([a, b])
    dst = np.concatenate([b, a])
    strength = np.concatenate([w, w]) if w is not None else pressure[dst]
    strength = np.where(np.isnan(strength), -np.inf, strength)
    order = np.argsort(src * n + dst)
    src, dst, strength = src[order], dst[order], strength[order]
    deg = np.bincount(src, minlength=n)
    rows = np.flatnonzero(deg)
    row_of = np.full(n, -1, dtype=np.int64)
    row_of[rows] = np.arange(rows.shape[0])
    starts = np.cumsum(deg) - deg
    col = np.arange(src.shape[0]) - starts[src]
    r = row_of[src]
    shape = (rows.shape[0], int(deg.max()))
    partner = np.full(shape, -1, dtype=np.int64)
    partner[r, col] = dst
    wmat = np.full(shape, -np.inf)
    wmat[r, col] = strength
    d = pos[dst] - pos[src]
    dist = np.hypot(d[:, 0], d[:, 1])
    # Coincident centres have no direction: NaN makes every comparison false, so never aligned.
    dist[dist == 0.0] = np.nan
    ux = np.zeros(shape)
    uy = np.zeros(shape)
    ux[r, col] = d[:, 0] / dist
    uy[r, col] = d[:, 1] / dist
    return _Partners(rows, deg, partner, wmat, ux, uy)


def _choose_links(t: _Partners, alignment: float, criterion: str) -> tuple[np.ndarray, np.ndarray]:
    """Rule 2: each row's two link targets (R,) each, −1 for none; the best accepted pair of
    partners, else the single strongest partner."""
    nrow, width = t.partner.shape
    best = np.argmax(t.strength, axis=1)
    ridx = np.arange(nrow)
    link0 = t.partner[ridx, best]
    link1 = np.full(nrow, -1, dtype=np.int64)
    if width >= 2:
        p, q = np.triu_indices(width, 1)  # column pairs in lexicographic order (tie-break)
        score, ok = pair_score(t.ux[:, p], t.uy[:, p], t.ux[:, q], t.uy[:, q], alignment,
                               criterion)  # (rows, pairs)
        valid = q[None, :] < t.deg[t.rows][:, None]
        score = np.where(valid & ok, score, np.inf)
        k = np.argmin(score, axis=1)
        paired = np.isfinite(score[ridx, k])
        link0 = np.where(paired, t.partner[ridx, p[k]], link0)
        link1 = np.where(paired, t.partner[ridx, q[k]], link1)
    return link0, link1


def _mutual_bonds(rows: np.ndarray, links: np.ndarray) -> np.ndarray:
    """Rule 3: (B, 2) bonds i < j, sorted, where both grains link to each other."""
    # Each grain has at most two links, so mutuality is a direct lookup.
    k = np.concatenate([rows, rows])
    t = np.concatenate([links[rows, 0], links[rows, 1]])
    has = t >= 0
    k, t = k[has], t[has]
    mutual = (links[t, 0] == k) | (links[t, 1] == k)
    sel = mutual & (k < t)
    bonds = np.stack([k[sel], t[sel]], axis=1)
    return bonds[np.lexsort((bonds[:, 1], bonds[:, 0]))]


def _canonical_labels(n: int, bonds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rules 4–5: (N,) labels of the bond graph's components and their (C,) lengths, largest
    first, equal lengths by smallest member index."""
    labels = np.full(n, -1, dtype=np.int64)
    if bonds.shape[0] == 0:
        return labels, np.zeros(0, dtype=np.int64)
    root = connected_components(n, bonds)
    members = np.zeros(n, dtype=bool)
    members[bonds.ravel()] = True
    roots, size = np.unique(root[members], return_counts=True)  # roots = smallest index, sorted
    rank = np.lexsort((roots, -size))
    label_of_root = np.empty(roots.shape[0], dtype=np.int64)
    label_of_root[rank] = np.arange(roots.shape[0])
    labels[members] = label_of_root[np.searchsorted(roots, root[members])]
    return labels, size[rank].astype(np.int64)


def _label(
    pos: np.ndarray,
    pressure: np.ndarray,
    pairs: np.ndarray,
    fn: np.ndarray | None,
    rule: ChainRule,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Core of the rule. Returns (labels (N,), bonds (B, 2), lengths (C,), links (N, 2))."""
    n = pressure.shape[0]
    links = np.full((n, 2), -1, dtype=np.int64)
    a, b, w = _strong_pairs(pressure, pairs, fn, rule.threshold)
    if a.shape[0] == 0:
        return (np.full(n, -1, dtype=np.int64), np.zeros((0, 2), dtype=np.int64),
                np.zeros(0, dtype=np.int64), links)
    if rule.linking == "maximal":
        bonds, links = maximal_bonds(pos, pressure, a, b, w, rule.alignment, rule.criterion)
    else:
        table = _partner_table(pos, pressure, a, b, w)
        links[table.rows, 0], links[table.rows, 1] = _choose_links(
            table, rule.alignment, rule.criterion)
        bonds = _mutual_bonds(table.rows, links)
    labels, lengths = _canonical_labels(n, bonds)
    return labels, bonds, lengths, links


def label_chains(
    position: np.ndarray,
    radius: np.ndarray,
    pressure: np.ndarray,
    pairs: np.ndarray,
    threshold: float = PAPER_RULE.threshold,
    alignment: float = PAPER_RULE.alignment,
    criterion: Criterion = PAPER_RULE.criterion,
    fn: np.ndarray | None = None,
    linking: Linking = PAPER_RULE.linking,
) -> np.ndarray:
    """Force-chain label of every grain: (N,) int64, canonical, −1 for grains in no chain.

    ``position`` (N, 2) cm, ``radius`` (N,) cm, ``pressure`` (N,) dyn (P_i over all contacts, walls
    included), ``pairs`` (M, 2) int grain–grain contacts (no wall rows), ``threshold`` dyn,
    ``alignment`` dimensionless (0.85 ≈ a bend of at most 31.8° for ``"collinear"``), ``fn`` (M,)
    optional normal force of each pair in dyn (decides the "strongest" partner; without it the
    partner's pressure decides), ``criterion`` and ``linking`` the readings of the paper's rule
    (:mod:`tmill.analysis.rule`). See the module docstring for the rule.
    """
    return ForceChains(threshold, alignment, criterion, linking).compute(
        position, radius, pressure, pairs, fn=fn
    ).labels


class ForceChains:
    """Force-chain labelling as a compute object (freud style): configure, compute, read results.

    Result properties after :meth:`compute`: ``labels`` (N,), ``lengths`` (C,) descending,
    ``members`` (list of C index arrays, ascending), ``bonds`` (B, 2) with i < j, ``n_chains``,
    ``links`` (N, 2) each grain's link targets (−1 = none), ``strong`` (N,) bool.
    """

    def __init__(
        self,
        threshold: float = PAPER_RULE.threshold,
        alignment: float = PAPER_RULE.alignment,
        criterion: Criterion = PAPER_RULE.criterion,
        linking: Linking = PAPER_RULE.linking,
    ) -> None:
        self.rule = ChainRule(threshold, alignment, criterion, linking)
        self._result: dict[str, Any] | None = None

    @classmethod
    def of(cls, rule: ChainRule) -> ForceChains:
        """A labeller for ``rule``."""
        return cls(rule.threshold, rule.alignment, rule.criterion, rule.linking)

    @property
    def threshold(self) -> float:
        """Pressure threshold P in dyn."""
        return self.rule.threshold

    @property
    def alignment(self) -> float:
        """Alignment a (dimensionless)."""
        return self.rule.alignment

    @property
    def criterion(self) -> Criterion:
        """How condition (3) is read: ``"collinear"``, ``"printed"`` or ``"cross"``."""
        return self.rule.criterion

    @property
    def linking(self) -> Linking:
        """Which bonds are kept: ``"mutual"`` or ``"maximal"``."""
        return self.rule.linking

    def compute(
        self,
        position: np.ndarray,
        radius: np.ndarray,
        pressure: np.ndarray,
        pairs: np.ndarray,
        fn: np.ndarray | None = None,
    ) -> ForceChains:
        """Label one configuration (arguments as in :func:`label_chains`); returns self."""
        pos, rad, p, pr, f = _check_inputs(position, radius, pressure, pairs, fn)
        labels, bonds, lengths, links = _label(pos, p, pr, f, self.rule)
        self._result = {
            "labels": labels, "bonds": bonds, "lengths": lengths, "links": links,
            "position": pos, "radius": rad, "pressure": p, "strong": p > self.threshold,
        }
        return self

    def compute_frame(self, frame: Frame) -> ForceChains:
        """Label a :class:`tmill.frame.Frame` from its grain–grain contacts and their F_N."""
        c = frame.contacts
        grain = c.j >= 0
        return self.compute(
            frame.position, frame.radius, frame.pressure, c.grain_pairs(), fn=c.fn[grain]
        )

    def _get(self, name: str) -> Any:
        if self._result is None:
            raise AttributeError(f"ForceChains.{name}: call compute() first")
        return self._result[name]

    @property
    def labels(self) -> np.ndarray:
        """(N,) int64 chain label per grain; 0 is the longest chain, −1 no chain."""
        return self._get("labels")

    @property
    def lengths(self) -> np.ndarray:
        """(C,) int64 number of grains per chain, in label order (descending)."""
        return self._get("lengths")

    @property
    def n_chains(self) -> int:
        return int(self.lengths.shape[0])

    @property
    def members(self) -> list[np.ndarray]:
        """C arrays of grain indices (ascending), one per chain in label order."""
        labels = self.labels
        idx = np.flatnonzero(labels >= 0)
        order = idx[np.argsort(labels[idx], kind="stable")]
        return np.split(order, np.cumsum(self.lengths)[:-1]) if self.n_chains else []

    @property
    def bonds(self) -> np.ndarray:
        """(B, 2) int64 chain bonds (i < j), sorted; a tree/path has L − 1 bonds, a ring L."""
        return self._get("bonds")

    @property
    def links(self) -> np.ndarray:
        """(N, 2) int64 the (up to two) grains each grain links to; a bond needs a mutual link."""
        return self._get("links")

    @property
    def strong(self) -> np.ndarray:
        """(N,) bool: P_i > threshold."""
        return self._get("strong")

    def plot(self, ax: Any = None, vmax: float | None = None, cmap: str = "viridis") -> Any:
        """Draw grains coloured by pressure (dyn) and chain bonds as black lines; returns ``ax``."""
        from matplotlib.collections import EllipseCollection, LineCollection
        from matplotlib.figure import Figure

        pos = self._get("position")
        rad = self._get("radius")
        p = self._get("pressure")
        if ax is None:  # a pyplot-free Figure: no global state, renders with Agg on savefig
            ax = Figure(figsize=(5.5, 5)).add_subplot()
        vmax = float(vmax) if vmax is not None else max(3.0 * self.threshold, 1.0)
        d = 2.0 * rad
        circles = EllipseCollection(
            d, d, np.zeros_like(d), units="xy", offsets=pos, offset_transform=ax.transData,
            cmap=cmap, edgecolors=["k" if s else "none" for s in self.strong], linewidths=0.4,
        )
        circles.set_array(p)
        circles.set_clim(0.0, vmax)
        ax.add_collection(circles)
        if self.bonds.shape[0]:
            ax.add_collection(LineCollection(pos[self.bonds], colors="k", linewidths=1.2))
        ax.set_aspect("equal")
        if pos.shape[0]:
            lo = (pos - rad[:, None]).min(axis=0)
            hi = (pos + rad[:, None]).max(axis=0)
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
        ax.figure.colorbar(circles, ax=ax, label="pressure $P_i$ (dyn)")
        ax.set_title(f"{self.n_chains} force chains (P > {self.threshold:g} dyn)")
        return ax
