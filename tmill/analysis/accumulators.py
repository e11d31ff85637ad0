"""Per-quantity accumulators of :class:`tmill.analysis.statistics.RunStatistics`.

Each one is configured once, fed one analysed frame at a time with ``add`` (an
:class:`AnalysedFrame`: positions, pressures and the frame's force chains), closed with
``finish`` where it gathers per-frame parts, and read afterwards.
numpy only; units cm, s, g, dyn, erg. The time-averaged maps are
:class:`tmill.analysis.maps.PressureMaps`, fed the same way.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tmill.analysis.chains import ForceChains
from tmill.analysis.fits import block_sem, exponential_fit, jackknife_error, linear_fit, spearman
from tmill.analysis.maps import close_pairs

__all__ = [
    "AnalysedFrame", "ChainRecords", "FrameGrains", "HighPressureEvents", "MillObservables",
    "PressureLevels", "PressureRatios", "level_key", "ratio_summary",
]

#: Contiguous blocks of frames of the L₀ jackknife.
JACKKNIFE_BLOCKS = 10


def level_key(level: float) -> str:
    """The key of a pressure level (dyn) in summaries and column names: ``1000.0`` → ``"1000"``."""
    return f"{level:g}"


def _cat(parts: list[np.ndarray], dtype: Any, width: int | None = None) -> np.ndarray:
    """Concatenate per-frame parts; an empty (0,) or (0, width) array when there are none."""
    if parts:
        return np.concatenate(parts).astype(dtype)
    return np.zeros((0,) if width is None else (0, width), dtype=dtype)


@dataclass(frozen=True)
class AnalysedFrame:
    """One frame as the accumulators see it.

    ``index``: its place among the analysed frames (0..F−1); ``position`` (N, 2) cm;
    ``pressure`` (N,) dyn; ``chains``: a :class:`ForceChains` that labelled this frame;
    ``velocity`` (N, 2) cm/s and ``omega`` (N,) rad/s when recorded, else None; ``radius``
    (N,) cm, ``mass`` (N,) g and ``inertia`` (N,) g cm² of the frame's grains (None: the run's
    arrays); ``ids`` (N,) int64 their stable ids in a run with breakage, whose N changes from
    frame to frame (None: a fixed N, grain k is row k in every frame).
    """

    index: int
    position: np.ndarray
    pressure: np.ndarray
    chains: ForceChains
    velocity: np.ndarray | None = None
    omega: np.ndarray | None = None
    radius: np.ndarray | None = None
    mass: np.ndarray | None = None
    inertia: np.ndarray | None = None
    ids: np.ndarray | None = None

    @functools.cached_property
    def finite(self) -> np.ndarray:
        """(N,) bool: grains with a finite pressure."""
        return np.isfinite(self.pressure)

    @functools.cached_property
    def in_chain(self) -> np.ndarray:
        """(N,) bool: grains in a force chain."""
        return self.chains.labels >= 0


@dataclass(frozen=True)
class FrameGrains:
    """Which grains the analysed frames hold: ``ids`` (F, W) int64, the id series of a run with
    breakage (−1 where a column is empty), or None for a fixed N; ``radius`` (N,) cm, ``mass``
    (N,) g and ``inertia`` (N,) g cm², the run's arrays (by id with breakage)."""

    ids: np.ndarray | None
    radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray

    def at(self, t: int) -> tuple[np.ndarray | slice, np.ndarray | None, np.ndarray,
                                  np.ndarray, np.ndarray]:
        """Analysed frame ``t``: (its columns of the padded series, its ids or None, its
        radius, mass, inertia)."""
        if self.ids is None:
            return slice(None), None, self.radius, self.mass, self.inertia
        keep = self.ids[t] >= 0
        ids = self.ids[t][keep]
        return keep, ids, self.radius[ids], self.mass[ids], self.inertia[ids]

    @property
    def count(self) -> np.ndarray:
        """(F,) int64 grains in each analysed frame."""
        if self.ids is None:
            raise ValueError("a run of fixed N: every frame holds all the run's grains")
        return (self.ids >= 0).sum(axis=1)

    def first_mass(self) -> float:
        """The mass (g) of the first analysed frame's grains."""
        return float(self.mass.sum() if self.ids is None else self.at(0)[3].sum())

    def mean_radius(self) -> float:
        """The mean radius (cm) over the analysed grain-frames (all grains for a fixed N)."""
        if self.ids is None:
            return float(self.radius.mean())
        return float(self.radius[self.ids[self.ids >= 0]].mean())


class PressureLevels:
    """Mean pressure over grain-frames, the fraction of grain-frames above each level (dyn), and
    the mean pressure of each frame."""

    def __init__(self, levels: Sequence[float], n_frames: int) -> None:
        self.levels = tuple(levels)
        self._above = np.zeros(len(self.levels))
        self._sum = 0.0
        self._count = 0
        #: (F,) mean P_i (dyn) of each frame's finite pressures, NaN where none.
        self.mean_series = np.zeros(n_frames)

    def add(self, fr: AnalysedFrame) -> None:
        p, finite = fr.pressure, fr.finite
        self._sum += float(p[finite].sum())
        self._count += int(finite.sum())
        for q, lev in enumerate(self.levels):
            self._above[q] += int((p > lev).sum())
        self.mean_series[fr.index] = float(p[finite].mean()) if finite.any() else np.nan

    @property
    def mean(self) -> float:
        """Mean P_i (dyn) over every finite grain-frame."""
        return self._sum / self._count if self._count else float("nan")

    @property
    def fraction_above(self) -> dict[str, float]:
        """``{level_key(P): fraction of grain-frames with P_i > P}``."""
        return {level_key(lev): self._above[q] / self._count if self._count else float("nan")
                for q, lev in enumerate(self.levels)}


class ChainRecords:
    """One record per chain and frame (length, max and mean pressure, members above each level)
    and what follows from them: the per-length table, the L₀ fit, the max-pressure trend.

    ``levels`` (dyn): the thresholds P of fig. 3; ``n_frames``: frames that will be added.
    """

    def __init__(self, levels: Sequence[float], n_frames: int) -> None:
        self.levels = tuple(levels)
        self.n_frames = int(n_frames)
        #: (F,) chains per frame and grains in a chain per frame.
        self.chains_per_frame = np.zeros(n_frames, dtype=np.int64)
        self.chain_grains = np.zeros(n_frames, dtype=np.int64)
        self._parts: dict[str, list[np.ndarray]] = {
            k: [] for k in ("frame", "length", "max", "mean", "above")}

    def add(self, fr: AnalysedFrame) -> None:
        fc, p = fr.chains, fr.pressure
        in_chain = fr.in_chain
        nc = fc.n_chains
        self.chains_per_frame[fr.index] = nc
        self.chain_grains[fr.index] = int(in_chain.sum())
        if nc == 0:
            return
        lab = fc.labels[in_chain]
        pm = p[in_chain]
        maxp = np.full(nc, -np.inf)
        np.maximum.at(maxp, lab, pm)
        above = np.stack(
            [np.bincount(lab, (pm > lev).astype(np.float64), nc) for lev in self.levels],
            axis=1) if self.levels else np.zeros((nc, 0))
        for key, part in (("frame", np.full(nc, fr.index, dtype=np.int64)),
                          ("length", fc.lengths), ("max", maxp),
                          ("mean", np.bincount(lab, pm, nc) / fc.lengths), ("above", above)):
            self._parts[key].append(part)

    def finish(self) -> None:
        """Gather the per-frame parts into the per-chain arrays (C,) over all frames in order:
        ``frame`` (analysed-frame index), ``length`` (grains), ``max_pressure`` and
        ``mean_pressure`` (dyn), and ``above`` (C, len(levels)) members above each level."""
        parts = self._parts
        self.frame = _cat(parts["frame"], np.int64)
        self.length = _cat(parts["length"], np.int64)
        self.max_pressure = _cat(parts["max"], np.float64)
        self.mean_pressure = _cat(parts["mean"], np.float64)
        self.above = _cat(parts["above"], np.float64, len(self.levels))

    def length_table(self) -> dict[str, np.ndarray]:
        """Per chain length L = 2..L_max (K,): ``L``, ``chains`` (total count), ``per_frame``
        (frequency per frame), ``max_pressure_mean`` / ``_std`` / ``_sem`` (dyn), and
        ``above_<P>`` the mean number of members with P_i > P, for each level."""
        lmax = int(self.length.max()) if self.length.size else 1
        L = np.arange(2, max(lmax, 1) + 1)
        idx = self.length - 2
        cnt = np.bincount(idx, minlength=L.shape[0]).astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.bincount(idx, self.max_pressure, L.shape[0])
            s2 = np.bincount(idx, self.max_pressure ** 2, L.shape[0])
            mean = s / cnt
            var = np.maximum(s2 / cnt - mean ** 2, 0.0) * cnt / np.maximum(cnt - 1, 1)
            out = {
                "L": L, "chains": cnt, "per_frame": cnt / self.n_frames,
                "max_pressure_mean": mean, "max_pressure_std": np.sqrt(var),
                "max_pressure_sem": np.where(cnt > 1, np.sqrt(var / cnt), np.nan),
            }
            for q, lev in enumerate(self.levels):
                out[f"above_{level_key(lev)}"] = (
                    np.bincount(idx, self.above[:, q], L.shape[0]) / cnt
                )
        return out

    def decay(self, min_count: int) -> dict[str, Any]:
        """:func:`exponential_fit` of the length frequency (lengths with ≥ ``min_count``
        chains) plus ``L0_err_jackknife``: delete-one-block jackknife over 10 contiguous blocks
        of frames (NaN with fewer than 20 frames), which respects the frame-to-frame
        correlation."""
        t = self.length_table()
        nf = self.n_frames
        fit = exponential_fit(t["L"], t["chains"], nf, min_count)
        fit["L0_err_jackknife"] = float("nan")
        blocks = JACKKNIFE_BLOCKS
        if nf >= 2 * blocks and fit["decays"]:
            edges = np.linspace(0, nf, blocks + 1).astype(int)
            block = np.searchsorted(edges, self.frame, side="right") - 1
            est = []
            for b in range(blocks):
                keep = block != b
                counts = np.bincount(self.length[keep] - 2, minlength=t["L"].shape[0])
                nfb = nf - (edges[b + 1] - edges[b])
                est.append(exponential_fit(t["L"], counts, nfb, min_count)["L0"])
            est = np.asarray(est)
            if np.isfinite(est).all():
                fit["L0_err_jackknife"] = jackknife_error(est)
        return fit

    def max_pressure_trend(self, min_chains: int) -> dict[str, Any]:
        """Does the mean maximal pressure grow with L? Over lengths with ≥ ``min_chains``
        chains: weighted linear slope (dyn per grain, weights 1/sem²), its error, Spearman ρ,
        and the ratio of the mean max pressure at the longest such L to that at L = 2."""
        t = self.length_table()
        sel = (t["chains"] >= min_chains) & np.isfinite(t["max_pressure_sem"]) & (
            t["max_pressure_sem"] > 0)
        L, y, e = t["L"][sel], t["max_pressure_mean"][sel], t["max_pressure_sem"][sel]
        fit = linear_fit(L, y, 1.0 / e ** 2)
        scale = math.sqrt(fit["chi2_red"]) if fit["chi2_red"] > 1.0 else 1.0
        return {
            "slope": fit["b"], "slope_err": fit["b_err"] * scale, "spearman": spearman(L, y),
            "L_min": int(L.min()) if L.size else None,
            "L_max": int(L.max()) if L.size else None, "points": int(L.size),
            "growth_ratio": float(y[-1] / y[0]) if L.size >= 2 and L[0] == 2 else float("nan"),
            "min_chains": min_chains,
        }


class PressureRatios:
    """P_i / P_i^(av) of chain members: P_i^(av) is the mean pressure of the non-chain grains
    within ``cutoff`` cm of the member's centre (the paper: 4 R̄)."""

    def __init__(self, cutoff: float) -> None:
        self.cutoff = float(cutoff)
        self._parts: list[np.ndarray] = []

    def add(self, fr: AnalysedFrame) -> None:
        if fr.chains.n_chains:
            self._parts.append(self.of(fr.position, fr.pressure, fr.in_chain))

    def of(self, pos: np.ndarray, p: np.ndarray, in_chain: np.ndarray) -> np.ndarray:
        """The ratios of one frame for the members with at least one non-chain grain within the
        cutoff whose mean pressure is positive: (K,) dimensionless."""
        a, b = close_pairs(pos, None, self.cutoff)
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

    def finish(self) -> None:
        """Gather ``values``: (K,) every ratio over all frames, in frame order."""
        self.values = _cat(self._parts, np.float64)


def ratio_summary(r: np.ndarray) -> dict[str, float]:
    """n, mean, median, 90th/99th percentile and max of the (K,) ratios (NaN when empty)."""
    if r.size == 0:
        nan = float("nan")
        return {"n": 0, "mean": nan, "median": nan, "p90": nan, "p99": nan, "max": nan}
    q = np.percentile(r, [50, 90, 99])
    return {"n": int(r.size), "mean": float(r.mean()), "median": float(q[0]),
            "p90": float(q[1]), "p99": float(q[2]), "max": float(r.max())}


class HighPressureEvents:
    """Where grains with P_i > ``high`` (dyn) sit: the angle from the bottom (rad, atan2(x, −y))
    and the distance from a wall of radius ``half`` (cm) of every such grain-frame."""

    def __init__(self, high: float, half: float) -> None:
        self.high, self.half = float(high), float(half)
        self._angle: list[np.ndarray] = []
        self._dist: list[np.ndarray] = []

    def add(self, fr: AnalysedFrame) -> None:
        pos = fr.position
        high = fr.finite & (fr.pressure > self.high)
        if high.any():
            self._angle.append(np.arctan2(pos[high, 0], -pos[high, 1]))
            self._dist.append(self.half - np.hypot(pos[high, 0], pos[high, 1]))

    def finish(self) -> None:
        """Gather ``angle`` (K,) from the bottom in rad, positive towards +x, and
        ``wall_distance`` (K,) in cm."""
        self.angle = _cat(self._angle, np.float64)
        self.wall_distance = _cat(self._dist, np.float64)


class MillObservables:
    """Centre of mass and kinetic energy per frame from the grains, with the recorded wall
    torque, drum speed and wall work; the torque balance and the power draw follow.

    ``mass``, ``inertia``: (N,) g and g cm²; ``recorded``: the run's (F,) series of the analysed
    frames ``drum_omega`` (rad/s), ``wall_torque`` (dyn cm), ``wall_work`` (erg) and
    ``kinetic_energy`` (erg). A frame with ``ids`` (a run with breakage) uses its own grains'
    masses and inertias, and the torque balance each frame's mass.
    """

    def __init__(self, mass: np.ndarray, inertia: np.ndarray,
                 recorded: dict[str, np.ndarray]) -> None:
        self.mass, self.inertia = mass, inertia
        self.total_mass = float(mass.sum())
        self.kinetic_energy_recorded = recorded["kinetic_energy"]
        self.wall_torque = recorded["wall_torque"]
        self.drum_omega = recorded["drum_omega"]
        self.wall_work = recorded["wall_work"]
        self._com: list[np.ndarray] = []
        self._ke: list[float] = []
        self._ke_parts = ""
        #: (F,) g the grains' mass in each frame, when it changes (a run with breakage).
        self.mass_series: np.ndarray | None = None
        self._masses: list[float] = []

    def add(self, fr: AnalysedFrame) -> None:
        m, inertia, total, pos = self.mass, self.inertia, self.total_mass, fr.position
        if fr.ids is not None:  # grains break: this frame's own grains
            m, inertia = fr.mass, fr.inertia
            total = float(m.sum())
            self._masses.append(total)
        self._com.append(np.array([(m * pos[:, 0]).sum(), (m * pos[:, 1]).sum()]) / total)
        if fr.velocity is None:
            return
        ke = 0.5 * (m * (fr.velocity ** 2).sum(-1)).sum()
        self._ke_parts = "velocity and mass"
        if fr.omega is not None:
            ke = ke + 0.5 * (inertia * fr.omega ** 2).sum()
            self._ke_parts = "velocity, omega, mass and inertia"
        self._ke.append(ke)

    def finish(self) -> None:
        """Gather ``com`` (F, 2) cm, drum axis at the origin, and ``kinetic_energy`` (F,) erg
        with its ``kinetic_energy_source`` (the recorded observable without velocities)."""
        self.com = np.array(self._com).reshape(-1, 2)
        if self._masses:
            self.mass_series = np.array(self._masses)
        if self._ke_parts:
            self.kinetic_energy = np.array(self._ke)
            self.kinetic_energy_source = self._ke_parts
        else:
            self.kinetic_energy = self.kinetic_energy_recorded
            self.kinetic_energy_source = "recorded kinetic_energy observable (no velocity recorded)"

    def torque_balance(self, g: float) -> dict[str, float]:
        """Steady state: ⟨τ_wall⟩ = M g ⟨x_cm⟩ (dyn cm; gravity's torque about the axis is
        −M g x_cm, grain–grain torques cancel), ``g`` in cm/s². Means with block errors."""
        tau = self.wall_torque
        tau_mean = float(np.nanmean(tau)) if np.isfinite(tau).any() else float("nan")
        mass = self.total_mass if self.mass_series is None else self.mass_series
        grav = mass * g * self.com[:, 0]
        g_mean = float(grav.mean())
        return {
            "wall_torque_mean": tau_mean, "wall_torque_sem": block_sem(tau),
            "gravity_torque_mean": g_mean, "gravity_torque_sem": block_sem(grav),
            "relative_difference": (tau_mean - g_mean) / abs(g_mean) if g_mean else float("nan"),
        }

    def power(self, time: np.ndarray) -> dict[str, float]:
        """Power draw Ω⟨τ_wall⟩ in erg/s (mean of Ω·τ over frames), and the same from the wall
        work, (W_last − W_first)/(t_last − t_first); ``time`` (F,) s."""
        prod = self.drum_omega * self.wall_torque
        p = float(np.nanmean(prod)) if np.isfinite(prod).any() else float("nan")
        w, t = self.wall_work, time
        pw = float("nan")
        if t.shape[0] >= 2 and np.isfinite(w[[0, -1]]).all() and t[-1] > t[0]:
            pw = float((w[-1] - w[0]) / (t[-1] - t[0]))
        return {"power_draw": p, "power_draw_sem": block_sem(prod), "power_from_wall_work": pw}
