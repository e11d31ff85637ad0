"""Small fits without scipy: weighted straight line, exponential decay of chain-length counts,
Spearman rank correlation, and standard errors of correlated time series.

numpy only. Every function takes plain arrays and returns plain floats or a dict of them; NaN
(never an exception) where there are too few points.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["block_sem", "exponential_fit", "jackknife_error", "linear_fit", "spearman"]


def linear_fit(x: np.ndarray, y: np.ndarray, w: np.ndarray) -> dict[str, float]:
    """Weighted least squares y ≈ a + b x with weights w = 1/σ².

    Returns a, b, their standard errors from the weights alone (``a_err``, ``b_err``), χ², the
    degrees of freedom, χ²_red and the weighted R². NaNs where fewer than two points.
    """
    x, y, w = (np.asarray(v, dtype=np.float64) for v in (x, y, w))
    nan = float("nan")
    out = {"a": nan, "b": nan, "a_err": nan, "b_err": nan, "chi2": nan, "dof": 0,
           "chi2_red": nan, "r2": nan, "points": int(x.shape[0])}
    if x.shape[0] < 2:
        return out
    s, sx, sy = w.sum(), (w * x).sum(), (w * y).sum()
    sxx, sxy = (w * x * x).sum(), (w * x * y).sum()
    delta = s * sxx - sx * sx
    if not delta > 0.0:
        return out
    b = (s * sxy - sx * sy) / delta
    a = (sxx * sy - sx * sxy) / delta
    chi2 = float((w * (y - a - b * x) ** 2).sum())
    dof = int(x.shape[0]) - 2
    ybar = sy / s
    ss = float((w * (y - ybar) ** 2).sum())
    out.update(
        a=float(a), b=float(b), a_err=float(math.sqrt(sxx / delta)),
        b_err=float(math.sqrt(s / delta)), chi2=chi2, dof=dof,
        chi2_red=chi2 / dof if dof > 0 else nan, r2=1.0 - chi2 / ss if ss > 0 else nan,
    )
    return out


def exponential_fit(
    lengths: np.ndarray, counts: np.ndarray, n_frames: int, min_count: int = 3
) -> dict[str, Any]:
    """Fit f(L) = A exp(−L / L₀) to chain-length counts.

    ``lengths`` (K,) chain lengths L, ``counts`` (K,) number of chains of that length over all
    ``n_frames`` frames. Weighted least squares on ln(count / n_frames) against L over the lengths
    with at least ``min_count`` chains (the log of a small Poisson count is biased), with weights
    w = count (Poisson: var ln n ≈ 1/n). ``L0`` = −1/b; ``L0_err`` = σ_b / b², σ_b from the weights
    and scaled by √χ²_red when χ²_red > 1 (chains persist over several frames, so counts are not
    independent and Poisson weights alone understate the error). ``A`` is per frame.
    """
    L = np.asarray(lengths, dtype=np.float64)
    n = np.asarray(counts, dtype=np.float64)
    sel = (n >= min_count) & (L >= 2)
    fit = linear_fit(L[sel], np.log(n[sel] / max(n_frames, 1)), n[sel])
    b, berr = fit["b"], fit["b_err"]
    scale = math.sqrt(fit["chi2_red"]) if fit["chi2_red"] > 1.0 else 1.0
    decays = bool(np.isfinite(b) and b < 0.0)
    nan = float("nan")
    return {
        "L0": -1.0 / b if decays else nan,
        "L0_err": berr * scale / (b * b) if decays else nan,
        "A": math.exp(fit["a"]) if np.isfinite(fit["a"]) else nan,
        "slope": b, "slope_err": berr * scale, "chi2_red": fit["chi2_red"], "r2": fit["r2"],
        "points": fit["points"],
        "L_min": int(L[sel].min()) if sel.any() else None,
        "L_max": int(L[sel].max()) if sel.any() else None,
        "min_count": int(min_count), "decays": decays,
    }


def _rank(x: np.ndarray) -> np.ndarray:
    """Ranks 1..n with ties given their average rank."""
    order = np.argsort(x, kind="stable")
    ranks = np.empty(x.shape[0])
    ranks[order] = np.arange(1, x.shape[0] + 1)
    _, inv, cnt = np.unique(x, return_inverse=True, return_counts=True)
    sums = np.bincount(inv, ranks)
    return sums[inv] / cnt[inv]


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman rank correlation ρ of two (n,) samples (NaN for n < 3 or a constant sample)."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if x.shape[0] < 3:
        return float("nan")
    rx, ry = _rank(x), _rank(y)
    sx, sy = rx.std(), ry.std()
    if sx == 0 or sy == 0:
        return float("nan")
    return float(((rx - rx.mean()) * (ry - ry.mean())).mean() / (sx * sy))


def block_sem(x: np.ndarray, blocks: int = 10) -> float:
    """Standard error of the mean of a time series (F,) from ``blocks`` contiguous block means.

    Successive frames are correlated, so the naive σ/√F is too small; block means are nearly
    independent once a block is longer than the correlation time. Falls back to σ/√F for fewer than
    2·blocks finite samples.
    """
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.shape[0] < 2:
        return float("nan")
    if x.shape[0] < 2 * blocks:
        return float(x.std(ddof=1) / math.sqrt(x.shape[0]))
    means = np.array([b.mean() for b in np.array_split(x, blocks)])
    return float(means.std(ddof=1) / math.sqrt(blocks))


def jackknife_error(estimates: np.ndarray) -> float:
    """Delete-one jackknife standard error from the (B,) estimates that each leave one of B
    blocks out: √((B − 1)/B · Σ (θ_b − θ̄)²), in the estimates' unit."""
    est = np.asarray(estimates, dtype=np.float64)
    blocks = est.shape[0]
    return float(math.sqrt((blocks - 1) / blocks * ((est - est.mean()) ** 2).sum()))
