"""Spatial tools: time-averaged lab-frame pressure maps (paper figs. 4–6), a numpy neighbour search,
and where the stress maximum sits. numpy only; cgs units (cm, dyn).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tmill.neighbours_np import pairs_within

__all__ = ["PressureMaps", "StressMaximum", "close_pairs", "stress_maximum", "stress_summary"]


def close_pairs(
    position: np.ndarray, radius: np.ndarray | None = None, cutoff: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """All pairs i < j closer than R_i + R_j + cutoff (``radius`` given) or than ``cutoff``.

    ``position`` (N, 2) cm, ``radius`` (N,) cm or None, ``cutoff`` cm. Returns ``(i, j)``, int64
    (M,) each, sorted by (i, j). A cell grid with a half stencil, vectorised: O(N) for bounded size
    ratios.
    """
    pos = np.asarray(position, dtype=np.float64).reshape(-1, 2)
    rad = np.zeros(len(pos)) if radius is None else np.asarray(radius, dtype=np.float64)
    i, j, _d = pairs_within(pos, rad, cutoff)
    return i, j


@dataclass(frozen=True)
class StressMaximum:
    """Where a map peaks.

    ``x``, ``y``: cell centre (cm); ``angle_deg``: atan2(x, −y) in degrees (0 at the bottom,
    positive towards +x, the rising side of a CCW drum); ``distance_from_wall``: D/2 − |r| (cm);
    ``value``: the smoothed peak value (map units).
    """

    x: float
    y: float
    angle_deg: float
    distance_from_wall: float
    value: float


def _box_smooth(field: np.ndarray, k: int, mask: np.ndarray | None = None) -> np.ndarray:
    """Mean over a (2k+1)² box of the cells where ``mask`` is True; NaN outside ``mask``.

    Cells no grain ever visited (outside the drum) are left out of the mean: counted as zeros they
    would pull the value down next to the wall, where the paper finds the maximum.
    """
    f = np.nan_to_num(field.astype(np.float64))
    m = np.ones(f.shape, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if k <= 0:
        return np.where(m, f, np.nan)
    pad_f = np.pad(np.where(m, f, 0.0), k)
    pad_m = np.pad(m.astype(np.float64), k)
    acc = np.zeros_like(f)
    cnt = np.zeros_like(f)
    ny, nx = f.shape
    for dy in range(2 * k + 1):
        for dx in range(2 * k + 1):
            acc += pad_f[dy : dy + ny, dx : dx + nx]
            cnt += pad_m[dy : dy + ny, dx : dx + nx]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(m & (cnt > 0), acc / cnt, np.nan)


def stress_maximum(
    field: np.ndarray,
    centres: np.ndarray,
    half_width: float,
    smooth: int = 1,
    mask: np.ndarray | None = None,
) -> StressMaximum:
    """Peak of ``field`` (bins, bins), indexed [iy, ix] on cell ``centres`` (bins,) cm.

    The field is first box-averaged over (2·smooth+1)² cells within ``mask`` so that one noisy cell
    does not decide the location; ``half_width`` = D/2 cm. NaNs when the field is empty.
    """
    sm = _box_smooth(field, smooth, mask)
    if not np.isfinite(sm).any() or np.nanmax(sm) <= 0.0:
        nan = float("nan")
        return StressMaximum(nan, nan, nan, nan, 0.0)
    iy, ix = np.unravel_index(int(np.nanargmax(sm)), sm.shape)
    x, y = float(centres[ix]), float(centres[iy])
    return StressMaximum(
        x=x, y=y, angle_deg=float(np.degrees(np.arctan2(x, -y))),
        distance_from_wall=float(half_width - np.hypot(x, y)), value=float(sm[iy, ix]),
    )


class PressureMaps:
    """Time-averaged pressure fields on a square lab-frame grid (paper figs. 4–6).

    The grid covers [−half_width, half_width]² cm (for a drum half_width = D/2) with
    ``bins`` × ``bins`` cells; a grain counts in the cell holding its centre. Feed frames with
    :meth:`add`. Results, each (bins, bins):

    - ``mean_pressure_nonchain``, ``mean_pressure_chain`` (dyn): mean P_i over the grain-frames of
      that kind in the cell (NaN where there were none);
    - ``high_count_nonchain``, ``high_count_chain``: grains with P_i > ``high`` per frame in the
      cell; ``high_density_*`` the same per cm² (independent of the grid size).

    Arrays are indexed ``[iy, ix]`` (row = y), so ``imshow(a, origin="lower", extent=m.extent)``
    draws them in the lab frame.
    """

    def __init__(self, half_width: float, bins: int = 40, high: float = 3000.0) -> None:
        if not half_width > 0.0:
            raise ValueError(f"half_width must be > 0 cm, got {half_width!r}")
        self.half_width = float(half_width)
        self.bins = int(bins)
        self.high = float(high)
        self.n_frames = 0
        shape = (self.bins, self.bins)
        self._sum = {k: np.zeros(shape) for k in ("chain", "nonchain")}
        self._count = {k: np.zeros(shape, dtype=np.int64) for k in ("chain", "nonchain")}
        self._high = {k: np.zeros(shape, dtype=np.int64) for k in ("chain", "nonchain")}

    @property
    def edges(self) -> np.ndarray:
        """(bins + 1,) cell edges in cm (same for x and y)."""
        return np.linspace(-self.half_width, self.half_width, self.bins + 1)

    @property
    def centres(self) -> np.ndarray:
        """(bins,) cell centres in cm."""
        e = self.edges
        return 0.5 * (e[1:] + e[:-1])

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x0, x1, y0, y1) in cm, for ``imshow``."""
        h = self.half_width
        return (-h, h, -h, h)

    @property
    def cell_area(self) -> float:
        """Area of one cell in cm²."""
        return (2.0 * self.half_width / self.bins) ** 2

    def add(self, position: np.ndarray, pressure: np.ndarray, in_chain: np.ndarray) -> None:
        """Accumulate one frame.

        ``position`` (N, 2) cm, ``pressure`` (N,) dyn, ``in_chain`` (N,) bool. Grains outside the
        grid or with a non-finite pressure are skipped.
        """
        pos = np.asarray(position, dtype=np.float64)
        p = np.asarray(pressure, dtype=np.float64)
        chain = np.asarray(in_chain, dtype=bool)
        scale = self.bins / (2.0 * self.half_width)
        with np.errstate(invalid="ignore"):
            ix = np.floor((pos[:, 0] + self.half_width) * scale)
            iy = np.floor((pos[:, 1] + self.half_width) * scale)
        inside = (ix >= 0) & (ix < self.bins) & (iy >= 0) & (iy < self.bins) & np.isfinite(p)
        flat = np.where(inside, iy * self.bins + ix, 0).astype(np.int64)
        size = self.bins * self.bins
        shape = (self.bins, self.bins)
        for kind, mask in (("chain", chain & inside), ("nonchain", ~chain & inside)):
            f = flat[mask]
            pk = p[mask]
            self._sum[kind] += np.bincount(f, pk, size).reshape(shape)
            self._count[kind] += np.bincount(f, minlength=size).reshape(shape)
            self._high[kind] += np.bincount(f[pk > self.high], minlength=size).reshape(shape)
        self.n_frames += 1

    def _mean(self, kind: str) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self._count[kind] > 0, self._sum[kind] / self._count[kind], np.nan)

    @property
    def mean_pressure_nonchain(self) -> np.ndarray:
        """Mean P_i (dyn) of non-chain grains in each cell; NaN where none were seen."""
        return self._mean("nonchain")

    @property
    def mean_pressure_chain(self) -> np.ndarray:
        """Mean P_i (dyn) of chain grains in each cell; NaN where none were seen."""
        return self._mean("chain")

    @property
    def samples_nonchain(self) -> np.ndarray:
        """(bins, bins) int: non-chain grain-frames seen in each cell."""
        return self._count["nonchain"].copy()

    @property
    def samples_chain(self) -> np.ndarray:
        """(bins, bins) int: chain grain-frames seen in each cell."""
        return self._count["chain"].copy()

    @property
    def occupancy_nonchain(self) -> np.ndarray:
        """Non-chain grains per frame in each cell."""
        return self._count["nonchain"] / max(self.n_frames, 1)

    @property
    def occupancy_chain(self) -> np.ndarray:
        """Chain grains per frame in each cell."""
        return self._count["chain"] / max(self.n_frames, 1)

    @property
    def high_count_nonchain(self) -> np.ndarray:
        """Non-chain grains with P_i > high, per frame, in each cell."""
        return self._high["nonchain"] / max(self.n_frames, 1)

    @property
    def high_count_chain(self) -> np.ndarray:
        """Chain grains with P_i > high, per frame, in each cell."""
        return self._high["chain"] / max(self.n_frames, 1)

    @property
    def high_density_nonchain(self) -> np.ndarray:
        """Non-chain grains with P_i > high per frame per cm²."""
        return self.high_count_nonchain / self.cell_area

    @property
    def high_density_chain(self) -> np.ndarray:
        """Chain grains with P_i > high per frame per cm²."""
        return self.high_count_chain / self.cell_area

    @property
    def visited(self) -> np.ndarray:
        """(bins, bins) bool: cells that held a grain in at least one frame."""
        return (self._count["chain"] + self._count["nonchain"]) > 0

    def stress_maximum(self, smooth: int = 1) -> StressMaximum:
        """Peak of all grains with P_i > high per frame (chain + non-chain), see
        :func:`stress_maximum`."""
        return stress_maximum(
            self.high_count_chain + self.high_count_nonchain, self.centres, self.half_width,
            smooth, mask=self.visited,
        )

    def table(self) -> dict[str, np.ndarray]:
        """Flat columns (bins²,) for CSV export: cell centre x, y (cm) and every field."""
        xc, yc = np.meshgrid(self.centres, self.centres)
        return {
            "x_cm": xc.ravel(),
            "y_cm": yc.ravel(),
            "mean_pressure_nonchain_dyn": self.mean_pressure_nonchain.ravel(),
            "mean_pressure_chain_dyn": self.mean_pressure_chain.ravel(),
            "occupancy_nonchain_per_frame": self.occupancy_nonchain.ravel(),
            "occupancy_chain_per_frame": self.occupancy_chain.ravel(),
            "high_nonchain_per_frame": self.high_count_nonchain.ravel(),
            "high_chain_per_frame": self.high_count_chain.ravel(),
        }


def stress_summary(maps: PressureMaps, angle: np.ndarray, wall_distance: np.ndarray,
                   drum: bool) -> dict[str, Any]:
    """Where the stress maximum sits, as the run summary reports it: the peak of the smoothed
    map of grains with P_i > ``maps.high`` per frame (``angle_deg`` from the bottom, degrees;
    ``distance_from_wall``, cm; ``peak_per_frame_per_cm2``), plus the circular-mean ``angle``
    (rad, (K,)) and median ``wall_distance`` (cm, (K,)) of all such grain-frames. Without a
    ``drum`` there is no wall: its distances are NaN."""
    sm = maps.stress_maximum(smooth=1)
    out: dict[str, Any] = {
        "x": sm.x, "y": sm.y, "angle_deg": sm.angle_deg,
        "distance_from_wall": sm.distance_from_wall,
        "peak_per_frame_per_cm2": sm.value / maps.cell_area,
        "threshold": maps.high, "events": int(angle.size),
        "events_mean_angle_deg": float("nan"), "events_median_wall_distance": float("nan"),
    }
    if angle.size:
        out["events_mean_angle_deg"] = float(np.degrees(np.arctan2(
            np.sin(angle).mean(), np.cos(angle).mean())))
        out["events_median_wall_distance"] = float(np.median(wall_distance))
    if not drum:
        out["distance_from_wall"] = float("nan")
        out["events_median_wall_distance"] = float("nan")
    return out
