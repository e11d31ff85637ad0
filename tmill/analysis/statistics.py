"""Statistics over a run's recorded frames, as in the paper (figs. 2–6) plus mill-level checks.

numpy + h5py only. ``RunStatistics().compute(run)`` reads every analysed frame once and fills:

- chain-length statistics (fig. 2 left, fig. 3): chains per frame, frequency of length L per frame,
  mean over chains of the maximal pressure vs L (fig. 2 right), mean number of grains per chain with
  P_i > P vs L for several P (fig. 3), and the exponential decay length L₀ of the frequency;
- the ratio P_i / P_i^(av) of chain members to the mean pressure of the non-chain grains within
  4 R̄ (R̄: mean radius);
- lab-frame maps (figs. 4–6, :class:`tmill.analysis.maps.PressureMaps`) and where the stress
  maximum sits;
- mill observables: centre of mass, kinetic energy, wall torque, power draw, and the steady-state
  torque balance ⟨τ_wall⟩ = M g ⟨x_cm⟩.

Units: cm, s, g, dyn, erg (power in erg/s). Frames are equally spaced in time, so frame averages are
time averages. :meth:`RunStatistics.summary` returns a JSON-ready dict (NaN → None).
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from tmill.analysis.chains import ForceChains
from tmill.analysis.maps import PressureMaps, close_pairs
from tmill.errors import OutputError, RunFileError
from tmill.io.runfile import RunFile

#: Thresholds P (dyn) of fig. 3: mean number of grains per chain with P_i > P.
LEVELS = (2000.0, 3000.0, 5000.0, 10000.0)
#: Thresholds (dyn) for the fraction of grain-frames above (summary ``pressure_fraction_above``).
FRACTION_LEVELS = (1000.0, 2000.0, 3000.0, 5000.0)
#: Log-spaced bin edges of the P_i / P_i^(av) histogram (dimensionless).
RATIO_EDGES = np.logspace(-1, 5, 61)

__all__ = [
    "FRACTION_LEVELS", "LEVELS", "RunStatistics", "block_sem", "exponential_fit", "linear_fit",
    "open_run", "spearman",
]


# ---------------------------------------------------------------------------------------------
# Small fits (no scipy)
# ---------------------------------------------------------------------------------------------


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


# ---------------------------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------------------------


def open_run(path: str | os.PathLike) -> RunFile:
    """Open a run file; anything unreadable becomes a one-line :class:`RunFileError`."""
    try:
        return RunFile(path)
    except RunFileError:
        raise
    except (OSError, KeyError, ValueError, TypeError, IndexError) as exc:
        raise RunFileError(
            f"{path}: not a readable tmill run file ({type(exc).__name__}: {exc}); "
            "check the path or re-run the scene"
        ) from None


def _json_ready(value: Any) -> Any:
    """Plain Python for ``json.dump``: numpy scalars → float/int, NaN/inf → None."""
    if isinstance(value, dict):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_ready(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    return value


def _key(level: float) -> str:
    return f"{level:g}"


# ---------------------------------------------------------------------------------------------
# The compute object
# ---------------------------------------------------------------------------------------------


class RunStatistics:
    """Paper statistics of one run (compute-object style).

    Settings: force-chain rule (``threshold`` dyn, ``alignment``, ``criterion``, see
    :mod:`tmill.analysis.chains`); ``levels`` (dyn) the thresholds P of fig. 3; ``high`` (dyn) the
    threshold of the high-pressure maps (the paper: 3000); ``bins`` map cells per side;
    ``neighbourhood`` the radius of the P^(av) neighbourhood in mean radii (the paper: 4);
    ``start``, ``stop``, ``stride`` select frames; ``min_fit_count`` the smallest chain count per
    length used in the L₀ fit; ``min_chains`` the smallest number of chains of a length used in the
    max-pressure trend.
    """

    def __init__(
        self,
        threshold: float = 1000.0,
        alignment: float = 0.85,
        criterion: str = "collinear",
        levels: tuple[float, ...] = LEVELS,
        high: float = 3000.0,
        bins: int = 40,
        neighbourhood: float = 4.0,
        start: int = 0,
        stop: int | None = None,
        stride: int = 1,
        min_fit_count: int = 3,
        min_chains: int = 5,
    ) -> None:
        self.chains = ForceChains(threshold, alignment, criterion)
        self.levels = tuple(float(x) for x in levels)
        self.high = float(high)
        self.bins = int(bins)
        self.neighbourhood = float(neighbourhood)
        self.start, self.stop, self.stride = int(start), stop, max(1, int(stride))
        self.min_fit_count = int(min_fit_count)
        self.min_chains = int(min_chains)
        self.notes: list[str] = []
        self._done = False

    # -- computing ---------------------------------------------------------------------------
    def compute(self, run: RunFile | str | os.PathLike) -> RunStatistics:
        """Analyse the selected frames of ``run`` (a :class:`RunFile` or a path); returns self."""
        own = not isinstance(run, RunFile)
        rf = open_run(run) if own else run
        try:
            self._compute(rf)
        except (OSError, KeyError) as exc:
            raise RunFileError(
                f"{rf.path}: damaged or incomplete run file ({type(exc).__name__}: {exc}); "
                "re-run the scene"
            ) from None
        finally:
            if own:
                rf.close()
        self._done = True
        return self

    def _compute(self, rf: RunFile) -> None:
        path = rf.path
        self.path = str(path)
        self.scene = rf.scene
        self.scene_name = str(rf.meta.get("scene_name", ""))
        self.truncated = bool(rf.truncated)
        self.frames_in_file = int(rf.n_frames)
        self.notes = []
        if rf.n_frames == 0:
            raise RunFileError(f"{path}: holds no committed frames; nothing to analyse")
        if not rf.has_contacts:
            raise RunFileError(
                f"{path}: this run did not record contacts; force chains need them "
                "(re-run with output.contacts = true)"
            )
        frames = np.arange(rf.n_frames)[self.start : self.stop : self.stride]
        if frames.shape[0] == 0:
            raise RunFileError(
                f"{path}: frame selection start={self.start} stop={self.stop} is empty "
                f"(the file has {rf.n_frames} frames)"
            )
        if self.truncated:
            self.notes.append(
                f"truncated run (status '{rf.status}'): analysed the {rf.n_frames} committed frames"
            )
        sl = slice(int(frames[0]), int(frames[-1]) + 1, self.stride)
        n = rf.n
        mass, inertia, radius = rf.mass, rf.inertia, rf.radius
        position = rf.series("position")[sl]
        pressure = rf.series("pressure")[sl]
        velocity = rf.series("velocity")[sl] if "velocity" in rf.quantities else None
        omega = rf.series("omega")[sl] if "omega" in rf.quantities else None
        obs = {k: np.asarray(rf.series(k)[sl], dtype=np.float64)
               for k in ("drum_omega", "wall_torque", "wall_work", "kinetic_energy")}
        self.frame_index = frames
        self.step = np.asarray(rf.step[sl])
        self.time = np.asarray(rf.time[sl])
        self.n_grains = n
        self.total_mass = float(mass.sum())
        self.mean_radius = float(radius.mean())
        self.drum_diameter = rf.drum_diameter
        mill = self.scene.get("mill") or {}
        self.drum_omega_scene = float(mill.get("omega", 0.0)) if mill else 0.0
        gravity = self.scene.get("gravity") or {}
        self.g = float(gravity["g"]) if "g" in gravity else float("nan")
        if not math.isfinite(self.g):
            self.notes.append("scene has no gravity.g: torque balance not checked")
        if self.scene.get("walls"):
            self.notes.append("scene has straight walls: the torque balance ignores their torque")

        if self.drum_diameter:
            half = 0.5 * float(self.drum_diameter)
        else:
            half = 1.02 * float(np.nanmax(np.abs(position))) or 1.0
            self.notes.append("no drum: maps cover the grains' extent; no wall distance")
        self.maps = PressureMaps(half, self.bins, self.high)

        nf = frames.shape[0]
        nlev = len(self.levels)
        flev = sorted(set(FRACTION_LEVELS) | {self.chains.threshold, self.high})
        self.fraction_levels = tuple(flev)
        above = np.zeros(len(flev))
        p_sum = 0.0
        p_count = 0
        self.chains_per_frame_series = np.zeros(nf, dtype=np.int64)
        self.chain_grains_series = np.zeros(nf, dtype=np.int64)
        self.pressure_mean_series = np.zeros(nf)
        chain_frame, chain_len, chain_maxp, chain_meanp, chain_above = [], [], [], [], []
        ratios = []
        event_angle, event_dist = [], []
        cutoff = self.neighbourhood * self.mean_radius
        for t, k in enumerate(frames):
            pos = np.asarray(position[t], dtype=np.float64)
            p = np.asarray(pressure[t], dtype=np.float64)
            c = rf.contacts(int(k))
            grain = c.j >= 0
            pairs = np.stack([c.i[grain], c.j[grain]], axis=1).astype(np.int64)
            fc = self.chains.compute(pos, radius, p, pairs, fn=np.asarray(c.fn)[grain])
            labels = fc.labels
            in_chain = labels >= 0
            nc = fc.n_chains
            finite = np.isfinite(p)
            p_sum += float(p[finite].sum())
            p_count += int(finite.sum())
            for q, lev in enumerate(flev):
                above[q] += int((p > lev).sum())
            self.pressure_mean_series[t] = float(p[finite].mean()) if finite.any() else np.nan
            self.chains_per_frame_series[t] = nc
            self.chain_grains_series[t] = int(in_chain.sum())
            self.maps.add(pos, p, in_chain)
            high = finite & (p > self.high)
            if high.any():
                event_angle.append(np.arctan2(pos[high, 0], -pos[high, 1]))
                event_dist.append(half - np.hypot(pos[high, 0], pos[high, 1]))
            if nc == 0:
                continue
            lab = labels[in_chain]
            pm = p[in_chain]
            maxp = np.full(nc, -np.inf)
            np.maximum.at(maxp, lab, pm)
            chain_frame.append(np.full(nc, t, dtype=np.int64))
            chain_len.append(fc.lengths)
            chain_maxp.append(maxp)
            chain_meanp.append(np.bincount(lab, pm, nc) / fc.lengths)
            chain_above.append(np.stack(
                [np.bincount(lab, (pm > lev).astype(np.float64), nc) for lev in self.levels],
                axis=1) if nlev else np.zeros((nc, 0)))
            ratios.append(self._ratios(pos, p, in_chain, cutoff))

        self.n_frames = int(nf)
        self.pressure_mean = p_sum / p_count if p_count else float("nan")
        self.pressure_fraction_above = {
            _key(lev): above[q] / p_count if p_count else float("nan")
            for q, lev in enumerate(flev)
        }

        def cat(parts: list[np.ndarray], dtype: Any, width: int | None = None) -> np.ndarray:
            if parts:
                return np.concatenate(parts).astype(dtype)
            return np.zeros((0,) if width is None else (0, width), dtype=dtype)

        #: Per chain (C_total,): frame (analysed-frame index), length, max and mean pressure (dyn),
        #: and (C_total, len(levels)) the number of members above each level.
        self.chain_frame = cat(chain_frame, np.int64)
        self.chain_length = cat(chain_len, np.int64)
        self.chain_max_pressure = cat(chain_maxp, np.float64)
        self.chain_mean_pressure = cat(chain_meanp, np.float64)
        self.chain_above = cat(chain_above, np.float64, nlev)
        self.pressure_ratio = cat(ratios, np.float64)
        self.event_angle = cat(event_angle, np.float64)
        self.event_wall_distance = cat(event_dist, np.float64)

        # Mill observables.
        m = mass[None, :]
        self.com = np.stack([(m * position[..., 0]).sum(1), (m * position[..., 1]).sum(1)],
                            axis=1) / self.total_mass
        if velocity is not None:
            ke = 0.5 * (m * (velocity ** 2).sum(-1)).sum(1)
            src = "velocity and mass"
            if omega is not None:
                ke = ke + 0.5 * (inertia[None, :] * omega ** 2).sum(1)
                src = "velocity, omega, mass and inertia"
            else:
                self.notes.append("no omega recorded: kinetic energy is translational only")
            self.kinetic_energy_series = ke
        else:
            self.kinetic_energy_series = obs["kinetic_energy"]
            src = "recorded kinetic_energy observable (no velocity recorded)"
        self.kinetic_energy_source = src
        self.kinetic_energy_recorded = obs["kinetic_energy"]
        self.wall_torque_series = obs["wall_torque"]
        self.drum_omega_series = obs["drum_omega"]
        self.wall_work_series = obs["wall_work"]

    def _ratios(self, pos: np.ndarray, p: np.ndarray, in_chain: np.ndarray,
                cutoff: float) -> np.ndarray:
        """P_i / P_i^(av) for the chain members with at least one non-chain grain within
        ``cutoff`` (cm) whose mean pressure is positive."""
        a, b = close_pairs(pos, None, cutoff)
        # Keep (member, non-member) pairs in both orientations.
        ma, mb = in_chain[a], in_chain[b]
        mem = np.concatenate([a[ma & ~mb], b[mb & ~ma]])
        oth = np.concatenate([b[ma & ~mb], a[mb & ~ma]])
        n = p.shape[0]
        s = np.bincount(mem, p[oth], n)
        k = np.bincount(mem, minlength=n)
        with np.errstate(invalid="ignore", divide="ignore"):
            pav = s / k
        ok = in_chain & (k > 0) & (pav > 0)
        return p[ok] / pav[ok]

    # -- derived results -----------------------------------------------------------------------
    def _need(self) -> None:
        if not self._done:
            raise AttributeError("RunStatistics: call compute(run) first")

    @property
    def length_table(self) -> dict[str, np.ndarray]:
        """Per chain length L = 2..L_max (K,): ``L``, ``chains`` (total count), ``per_frame``
        (frequency per frame), ``max_pressure_mean`` / ``_std`` / ``_sem`` (dyn), and
        ``above_<P>`` the mean number of members with P_i > P, for each level."""
        self._need()
        lmax = int(self.chain_length.max()) if self.chain_length.size else 1
        L = np.arange(2, max(lmax, 1) + 1)
        idx = self.chain_length - 2
        cnt = np.bincount(idx, minlength=L.shape[0]).astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.bincount(idx, self.chain_max_pressure, L.shape[0])
            s2 = np.bincount(idx, self.chain_max_pressure ** 2, L.shape[0])
            mean = s / cnt
            var = np.maximum(s2 / cnt - mean ** 2, 0.0) * cnt / np.maximum(cnt - 1, 1)
            out = {
                "L": L, "chains": cnt, "per_frame": cnt / self.n_frames,
                "max_pressure_mean": mean, "max_pressure_std": np.sqrt(var),
                "max_pressure_sem": np.where(cnt > 1, np.sqrt(var / cnt), np.nan),
            }
            for q, lev in enumerate(self.levels):
                out[f"above_{_key(lev)}"] = (
                    np.bincount(idx, self.chain_above[:, q], L.shape[0]) / cnt
                )
        return out

    @property
    def chain_length_decay(self) -> dict[str, Any]:
        """Exponential fit of the length frequency (:func:`exponential_fit`) plus
        ``L0_err_jackknife``: delete-one-block jackknife over 10 contiguous blocks of frames
        (NaN with fewer than 20 frames), which respects the frame-to-frame correlation."""
        self._need()
        t = self.length_table
        fit = exponential_fit(t["L"], t["chains"], self.n_frames, self.min_fit_count)
        fit["L0_err_jackknife"] = float("nan")
        blocks = 10
        if self.n_frames >= 2 * blocks and fit["decays"]:
            edges = np.linspace(0, self.n_frames, blocks + 1).astype(int)
            block = np.searchsorted(edges, self.chain_frame, side="right") - 1
            est = []
            for b in range(blocks):
                keep = block != b
                counts = np.bincount(self.chain_length[keep] - 2, minlength=t["L"].shape[0])
                nfb = self.n_frames - (edges[b + 1] - edges[b])
                est.append(exponential_fit(t["L"], counts, nfb, self.min_fit_count)["L0"])
            est = np.asarray(est)
            if np.isfinite(est).all():
                fit["L0_err_jackknife"] = float(
                    math.sqrt((blocks - 1) / blocks * ((est - est.mean()) ** 2).sum())
                )
        return fit

    @property
    def max_pressure_trend(self) -> dict[str, Any]:
        """Does the mean maximal pressure grow with L? Over lengths with ≥ ``min_chains`` chains:
        weighted linear slope (dyn per grain, weights 1/sem²), its error, Spearman ρ, and the ratio
        of the mean max pressure at the longest such L to that at L = 2."""
        self._need()
        t = self.length_table
        sel = (t["chains"] >= self.min_chains) & np.isfinite(t["max_pressure_sem"]) & (
            t["max_pressure_sem"] > 0)
        L, y, e = t["L"][sel], t["max_pressure_mean"][sel], t["max_pressure_sem"][sel]
        fit = linear_fit(L, y, 1.0 / e ** 2)
        scale = math.sqrt(fit["chi2_red"]) if fit["chi2_red"] > 1.0 else 1.0
        return {
            "slope": fit["b"], "slope_err": fit["b_err"] * scale, "spearman": spearman(L, y),
            "L_min": int(L.min()) if L.size else None, "L_max": int(L.max()) if L.size else None,
            "points": int(L.size),
            "growth_ratio": float(y[-1] / y[0]) if L.size >= 2 and L[0] == 2 else float("nan"),
            "min_chains": self.min_chains,
        }

    @property
    def pressure_ratio_summary(self) -> dict[str, float]:
        """P_i / P_i^(av) over chain-member grain-frames: n, mean, median, 90th/99th pct, max."""
        self._need()
        r = self.pressure_ratio
        if r.size == 0:
            nan = float("nan")
            return {"n": 0, "mean": nan, "median": nan, "p90": nan, "p99": nan, "max": nan}
        q = np.percentile(r, [50, 90, 99])
        return {"n": int(r.size), "mean": float(r.mean()), "median": float(q[0]),
                "p90": float(q[1]), "p99": float(q[2]), "max": float(r.max())}

    @property
    def stress_max(self) -> dict[str, Any]:
        """Where the stress maximum sits: the peak of the smoothed map of grains with P_i > high
        per frame (angle from the bottom in degrees, distance from the wall in cm), plus the
        circular-mean angle and median wall distance of all P_i > high grain-frames."""
        self._need()
        sm = self.maps.stress_maximum(smooth=1)
        out: dict[str, Any] = {
            "x": sm.x, "y": sm.y, "angle_deg": sm.angle_deg,
            "distance_from_wall": sm.distance_from_wall,
            "peak_per_frame_per_cm2": sm.value / self.maps.cell_area,
            "threshold": self.high, "events": int(self.event_angle.size),
        }
        if self.event_angle.size:
            out["events_mean_angle_deg"] = float(np.degrees(np.arctan2(
                np.sin(self.event_angle).mean(), np.cos(self.event_angle).mean())))
            out["events_median_wall_distance"] = float(np.median(self.event_wall_distance))
        else:
            out["events_mean_angle_deg"] = float("nan")
            out["events_median_wall_distance"] = float("nan")
        if not self.drum_diameter:
            out["distance_from_wall"] = float("nan")
            out["events_median_wall_distance"] = float("nan")
        return out

    @property
    def com_mean(self) -> tuple[float, float]:
        """Time-averaged centre of mass (x, y) in cm, drum axis at the origin."""
        self._need()
        return float(self.com[:, 0].mean()), float(self.com[:, 1].mean())

    @property
    def com_angle_deg(self) -> float:
        """atan2(⟨x_cm⟩, −⟨y_cm⟩) in degrees: 0 with the charge straight below the axis, positive
        towards +x (the rising side when Ω > 0, counter-clockwise)."""
        x, y = self.com_mean
        return float(np.degrees(np.arctan2(x, -y)))

    @property
    def torque_balance(self) -> dict[str, float]:
        """Steady state: ⟨τ_wall⟩ = M g ⟨x_cm⟩ (dyn cm; gravity's torque about the axis is
        −M g x_cm, grain–grain torques cancel). Means with block standard errors."""
        self._need()
        tau = self.wall_torque_series
        tau_mean = float(np.nanmean(tau)) if np.isfinite(tau).any() else float("nan")
        grav = self.total_mass * self.g * self.com[:, 0]
        g_mean = float(grav.mean())
        return {
            "wall_torque_mean": tau_mean, "wall_torque_sem": block_sem(tau),
            "gravity_torque_mean": g_mean, "gravity_torque_sem": block_sem(grav),
            "relative_difference": (tau_mean - g_mean) / abs(g_mean) if g_mean else float("nan"),
        }

    @property
    def power(self) -> dict[str, float]:
        """Power draw Ω⟨τ_wall⟩ in erg/s (mean of Ω·τ over frames), and the same from the wall
        work, (W_last − W_first)/(t_last − t_first)."""
        self._need()
        prod = self.drum_omega_series * self.wall_torque_series
        p = float(np.nanmean(prod)) if np.isfinite(prod).any() else float("nan")
        w, t = self.wall_work_series, self.time
        pw = float("nan")
        if t.shape[0] >= 2 and np.isfinite(w[[0, -1]]).all() and t[-1] > t[0]:
            pw = float((w[-1] - w[0]) / (t[-1] - t[0]))
        return {"power_draw": p, "power_draw_sem": block_sem(prod), "power_from_wall_work": pw}

    # -- summary and export -------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (units: cm, s, g, dyn, erg, erg/s; angles in degrees)."""
        self._need()
        tb = self.torque_balance
        pw = self.power
        ke = self.kinetic_energy_series
        ker = self.kinetic_energy_recorded
        x, y = self.com_mean
        out = {
            "file": self.path, "scene_name": self.scene_name, "frames": self.n_frames,
            "frames_in_file": self.frames_in_file, "truncated": self.truncated,
            "time_start": float(self.time[0]), "time_end": float(self.time[-1]),
            "grains": self.n_grains, "total_mass": self.total_mass,
            "drum_diameter": self.drum_diameter, "drum_omega": self.drum_omega_scene,
            "chain_rule": {"threshold": self.chains.threshold, "alignment": self.chains.alignment,
                           "criterion": self.chains.criterion},
            "pressure_mean": self.pressure_mean,
            "pressure_fraction_above": self.pressure_fraction_above,
            "com_x_mean": x, "com_y_mean": y, "com_angle_deg": self.com_angle_deg,
            "kinetic_energy_mean": float(np.nanmean(ke)) if np.isfinite(ke).any() else None,
            "kinetic_energy_source": self.kinetic_energy_source,
            "kinetic_energy_recorded_mean": (
                float(np.nanmean(ker)) if np.isfinite(ker).any() else None),
            "chains_per_frame": float(self.chains_per_frame_series.mean()),
            "chain_grain_fraction": float(self.chain_grains_series.mean() / self.n_grains),
            "chain_length_mean": (
                float(self.chain_length.mean()) if self.chain_length.size else None),
            "chain_length_max": int(self.chain_length.max()) if self.chain_length.size else 0,
            "chain_length_decay": self.chain_length_decay,
            "max_pressure_vs_length": self.max_pressure_trend,
            "pressure_ratio": self.pressure_ratio_summary,
            "stress_maximum": self.stress_max,
            "wall_torque_mean": tb["wall_torque_mean"],
            "wall_torque_sem": tb["wall_torque_sem"],
            "gravity_torque_mean": tb["gravity_torque_mean"],
            "torque_balance": tb,
            "power_draw": pw["power_draw"],
            "power_draw_W": pw["power_draw"] * 1e-7,
            "power_from_wall_work": pw["power_from_wall_work"],
            "notes": list(self.notes),
        }
        return _json_ready(out)

    def write_csv(self, directory: str | os.PathLike, overwrite: bool = False) -> list[Path]:
        """Write per_frame.csv, chain_lengths.csv, chains.csv, pressure_ratio.csv and maps.csv
        into ``directory`` (created if missing). Returns the paths written."""
        self._need()
        d = Path(directory)
        names = ("per_frame.csv", "chain_lengths.csv", "chains.csv", "pressure_ratio.csv",
                 "maps.csv")
        paths = [d / name for name in names]
        if not overwrite:
            for p in paths:
                if p.exists():
                    raise OutputError(f"{p}: already exists; pass --overwrite to replace it")
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{d}: cannot create the CSV directory ({exc.strerror})") from None
        per_frame = {
            "frame": self.frame_index, "step": self.step, "time_s": self.time,
            "chains": self.chains_per_frame_series, "chain_grains": self.chain_grains_series,
            "pressure_mean_dyn": self.pressure_mean_series, "x_com_cm": self.com[:, 0],
            "y_com_cm": self.com[:, 1], "kinetic_energy_erg": self.kinetic_energy_series,
            "wall_torque_dyn_cm": self.wall_torque_series,
            "drum_omega_rad_s": self.drum_omega_series, "wall_work_erg": self.wall_work_series,
        }
        t = self.length_table
        lengths = {"L": t["L"], "chains": t["chains"], "per_frame": t["per_frame"],
                   "max_pressure_mean_dyn": t["max_pressure_mean"],
                   "max_pressure_std_dyn": t["max_pressure_std"],
                   "max_pressure_sem_dyn": t["max_pressure_sem"]}
        for lev in self.levels:
            lengths[f"above_{_key(lev)}_dyn"] = t[f"above_{_key(lev)}"]
        chains = {"frame": self.frame_index[self.chain_frame] if self.chain_frame.size
                  else self.chain_frame, "length": self.chain_length,
                  "max_pressure_dyn": self.chain_max_pressure,
                  "mean_pressure_dyn": self.chain_mean_pressure}
        for q, lev in enumerate(self.levels):
            chains[f"above_{_key(lev)}_dyn"] = self.chain_above[:, q]
        hist, edges = np.histogram(self.pressure_ratio, bins=RATIO_EDGES)
        ratio = {"ratio_lo": edges[:-1], "ratio_hi": edges[1:], "count": hist}
        tables = (per_frame, lengths, chains, ratio, self.maps.table())
        for p, table in zip(paths, tables, strict=True):
            _write_table(p, table)
        return paths


def _write_table(path: Path, columns: dict[str, np.ndarray]) -> None:
    names = list(columns)
    cols = [np.asarray(columns[k]) for k in names]
    try:
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(names)
            for row in zip(*cols, strict=True):
                w.writerow([_cell(v) for v in row])
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror}); check the directory") from None


def _cell(v: Any) -> str:
    if isinstance(v, (np.integer, int)):
        return str(int(v))
    f = float(v)
    return "" if math.isnan(f) else repr(f)


def write_json(path: str | os.PathLike, summary: dict[str, Any], overwrite: bool = False) -> Path:
    """Write ``summary`` as strict JSON (NaN already mapped to null) to ``path``."""
    import json

    p = Path(path)
    if p.exists() and not overwrite:
        raise OutputError(f"{p}: already exists; pass --overwrite to replace it")
    try:
        p.write_text(json.dumps(_json_ready(summary), indent=2, allow_nan=False) + "\n")
    except OSError as exc:
        raise OutputError(f"{p}: cannot write ({exc.strerror}); check the directory") from None
    return p


def _fmt(v: Any, spec: str = ".4g", unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:{spec}}" + (f" {unit}" if unit else "")


def format_summary(s: dict[str, Any]) -> str:
    """A readable multi-line text of a :meth:`RunStatistics.summary` dict."""
    d = s["chain_length_decay"]
    t = s["max_pressure_vs_length"]
    r = s["pressure_ratio"]
    sm = s["stress_maximum"]
    tb = s["torque_balance"]
    rule = s["chain_rule"]
    frac = ", ".join(
        f"> {k} dyn: {_fmt(v, '.3f')}" for k, v in s["pressure_fraction_above"].items()
    )
    rel = tb["relative_difference"]
    rel = 100.0 * rel if rel is not None else None
    lines = [
        f"{s['file']}  ({s['scene_name'] or 'unnamed scene'})",
        f"  frames            {s['frames']} of {s['frames_in_file']}"
        f"{' (truncated run)' if s['truncated'] else ''}, t = {_fmt(s['time_start'], '.3f')}"
        f" .. {_fmt(s['time_end'], '.3f')} s; {s['grains']} grains, drum Ω = "
        f"{_fmt(s['drum_omega'], '.3g', 'rad/s')}",
        f"  chain rule        P > {rule['threshold']:g} dyn, {rule['criterion']}, alignment "
        f"{rule['alignment']:g}",
        f"  pressure          mean {_fmt(s['pressure_mean'], '.4g', 'dyn')}; fraction {frac}",
        f"  chains            {_fmt(s['chains_per_frame'], '.2f')} per frame, "
        f"{_fmt(100 * s['chain_grain_fraction'], '.1f')} % of grains, mean length "
        f"{_fmt(s['chain_length_mean'], '.2f')}, longest {s['chain_length_max']}",
        f"  length decay      L0 = {_fmt(d['L0'], '.3g')} ± {_fmt(d['L0_err'], '.2g')} "
        f"(jackknife ± {_fmt(d['L0_err_jackknife'], '.2g')}) grains over L = {d['L_min']}.."
        f"{d['L_max']}, R² = {_fmt(d['r2'], '.3f')}",
        f"  max P vs L        slope {_fmt(t['slope'], '.3g')} ± {_fmt(t['slope_err'], '.2g')} "
        f"dyn/grain, Spearman {_fmt(t['spearman'], '.2f')}, ratio L_max/L=2 "
        f"{_fmt(t['growth_ratio'], '.2f')} (L = {t['L_min']}..{t['L_max']})",
        f"  P_i/P_av (chains) median {_fmt(r['median'], '.3g')}, 99th pct {_fmt(r['p99'], '.3g')},"
        f" max {_fmt(r['max'], '.3g')} (n = {r['n']})",
        f"  stress maximum    {_fmt(sm['angle_deg'], '.0f')}° from the bottom, "
        f"{_fmt(sm['distance_from_wall'], '.2f', 'cm')} from the wall (map of P > "
        f"{sm['threshold']:g} dyn); events: mean angle {_fmt(sm['events_mean_angle_deg'], '.0f')}"
        f"°, median wall distance {_fmt(sm['events_median_wall_distance'], '.2f', 'cm')}",
        f"  centre of mass    ({_fmt(s['com_x_mean'], '.3f')}, {_fmt(s['com_y_mean'], '.3f')}) cm,"
        f" angle {_fmt(s['com_angle_deg'], '.1f')}°",
        f"  kinetic energy    {_fmt(s['kinetic_energy_mean'], '.4g', 'erg')} (mean; from "
        f"{s['kinetic_energy_source']})",
        f"  wall torque       {_fmt(tb['wall_torque_mean'], '.4g')} ± "
        f"{_fmt(tb['wall_torque_sem'], '.2g', 'dyn cm')}; M g <x_cm> = "
        f"{_fmt(tb['gravity_torque_mean'], '.4g', 'dyn cm')} (difference "
        f"{_fmt(rel, '+.1f')} %)",
        f"  power draw        Ω<τ> = {_fmt(s['power_draw'], '.4g', 'erg/s')} "
        f"({_fmt(s['power_draw_W'], '.3g', 'W')}); from wall work "
        f"{_fmt(s['power_from_wall_work'], '.4g', 'erg/s')}",
    ]
    lines += [f"  note              {n}" for n in s.get("notes", [])]
    return "\n".join(lines)
