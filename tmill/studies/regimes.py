"""Drum regimes from measured criteria: slipping, rolling, cascading, cataracting, centrifuging.

:func:`measure` reads a run file's frames (positions, velocities, contacts; numpy + h5py only) and
returns time averages, all dimensionless or in degrees:

- ``airborne_fraction``: the fraction of grains in free flight: no contact at the frame instant
  and a gap of at least one mean radius R̄ to every other grain and to the wall.
- ``contact_free_fraction``: the fraction of grains with no contact at all at the frame instant —
  mostly the grains of the collisional flowing layer between two collisions (plus rattlers).
- ``corotating_fraction``: the fraction of grains moving with the drum as a rigid body,
  |v − Ω ẑ × r| < ``COROTATE_TOL`` · Ω D/2 (within 20 % of the wall speed).
- ``wall_speed_ratio``: the median, over the grain–frames touching the drum wall, of the grain
  centre's tangential speed over the rigid-rotation speed at its radius, v_θ / (Ω r): 1 when the
  wall carries the grains along, 0 when they rest while the wall slides past.
- ``com_radius_fraction``: |⟨r_cm⟩| / (D/2), the distance of the mean centre of mass from the
  axis (≈ 0.45 for a bed at rest at the paper's fill, → 0 for a ring on the wall).
- ``repose_angle_deg``: the dynamic angle of repose, the slope of a straight line fitted to the
  central ``ANGLE_SPAN`` (60 %) of the time-averaged free surface (the top of the grains in
  contact, per column of width 2 R̄, columns seen in at least half the frames), positive when the
  surface rises towards +x (the side the drum lifts for Ω > 0).
- ``surface_bow``: how curved that surface is: the largest distance between a cubic and a straight
  line fitted to its central ``BOW_SPAN`` (80 %), divided by the width fitted. A flat surface
  gives ≈ 0.02 (the grain-scale roughness left in a 2 s average), the kidney/S shape of
  cascading more.
- ``frames_used``.

:func:`classify` turns them into a regime, in this order (thresholds below, docs/studies.md):

1. ``static``: Ω = 0.
2. ``slipping``: wall_speed_ratio < ``SLIP_MAX`` — the wall does not drive the bed.
3. ``centrifuging``: corotating_fraction ≥ ``CENTRIFUGE_COROTATING`` and com_radius_fraction <
   ``CENTRIFUGE_COM`` — the charge rides round with the drum, spread along the wall.
4. ``cataracting``: airborne_fraction ≥ ``CATARACT_AIRBORNE`` — grains are thrown into free flight.
5. ``cascading``: surface_bow ≥ ``CASCADE_BOW`` — a curved (kidney) surface.
6. ``rolling``: otherwise — a flat surface with a thin flowing layer.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from tmill.analysis.maps import close_pairs
from tmill.io.runfile import RunFile

REGIMES = ("static", "slipping", "rolling", "cascading", "cataracting", "centrifuging", "unknown")
#: Colours for plots (one per regime).
COLOURS = {
    "static": "#999999", "slipping": "#8c564b", "rolling": "#2ca02c", "cascading": "#1f77b4",
    "cataracting": "#ff7f0e", "centrifuging": "#d62728", "unknown": "#cccccc",
}

COROTATE_TOL = 0.2
ANGLE_SPAN = 0.6
BOW_SPAN = 0.8
SLIP_MAX = 0.5
CENTRIFUGE_COROTATING = 0.8
CENTRIFUGE_COM = 0.2
CATARACT_AIRBORNE = 0.02
CASCADE_BOW = 0.03
#: Most frames analysed per run (evenly spaced); the averages converge well before.
MAX_FRAMES = 200

METRICS = ("airborne_fraction", "contact_free_fraction", "corotating_fraction",
           "wall_speed_ratio", "com_radius_fraction", "repose_angle_deg", "surface_bow",
           "frames_used")

#: Froude-number bands of the regimes for a gripping wall (Mellmann 2001), lower and upper Fr;
#: the bands overlap.
MELLMANN_BANDS: dict[str, tuple[float, float]] = {
    "slipping": (0.0, 1e-4), "rolling": (1e-4, 1e-2), "cascading": (1e-3, 1e-1),
    "cataracting": (1e-1, 1.0), "centrifuging": (1.0, math.inf),
}


def froude(omega: float, diameter: float, g: float) -> float:
    """Fr = Ω² (D/2) / g."""
    return omega * omega * 0.5 * diameter / g if g > 0 else math.nan


def critical_omega(diameter: float, g: float) -> float:
    """Ω_c = √(2 g / D) (rad/s), where centrifugal acceleration at the wall equals g."""
    return math.sqrt(2.0 * g / diameter) if diameter > 0 else math.nan


def expected_regimes(fr: float) -> list[str]:
    """The regimes Mellmann (2001) expects at Froude number ``fr`` (bands overlap)."""
    return [k for k, (lo, hi) in MELLMANN_BANDS.items() if lo <= fr < hi]


def measure(run: RunFile | str | os.PathLike, max_frames: int = MAX_FRAMES) -> dict[str, Any]:
    """Regime metrics of a run (see the module doc). NaN where a quantity is unavailable (no
    velocities recorded, no contacts, Ω = 0, no drum)."""
    own = not isinstance(run, RunFile)
    rf = RunFile(run) if own else run
    try:
        return _measure(rf, max_frames)
    finally:
        if own:
            rf.close()


def _measure(rf: RunFile, max_frames: int) -> dict[str, Any]:
    nan = float("nan")
    out: dict[str, Any] = {k: nan for k in METRICS}
    out["frames_used"] = 0
    nf = rf.n_frames
    if nf == 0 or not rf.drum_diameter:
        return out
    half = 0.5 * float(rf.drum_diameter)
    omega = float(rf.scene.mill.omega) if rf.scene.mill is not None else 0.0
    frames = np.unique(np.linspace(0, nf - 1, min(nf, max_frames)).round().astype(int))
    # With breakage the series are padded and the tables by id: each frame's grains by its ids.
    ids = np.asarray(rf.series("id"), dtype=np.int64)[frames] if rf.variable else None
    radius, mass = rf.radius, rf.mass
    rbar = float(radius.mean() if ids is None else radius[ids[ids >= 0]].mean())
    has_v = "velocity" in rf.quantities
    width = 2.0 * rbar
    nbins = int(math.ceil(2 * half / width))
    top_sum = np.zeros(nbins)
    top_cnt = np.zeros(nbins)
    airborne, free, corot, ratios, com = [], [], [], [], []
    pos_all = rf.series("position")
    vel_all = rf.series("velocity") if has_v else None
    for t, k in enumerate(frames):
        rows = slice(None) if ids is None else ids[t] >= 0
        if ids is not None:
            radius, mass = rf.radius[ids[t][rows]], rf.mass[ids[t][rows]]
        n = radius.shape[0]
        pos = np.asarray(pos_all[k][rows], dtype=np.float64)
        com.append((mass[:, None] * pos).sum(0) / mass.sum())
        touched = np.zeros(n, dtype=bool)
        wall = np.zeros(0, dtype=np.int64)
        if rf.has_contacts:
            c = rf.contacts(int(k))
            i, j = np.asarray(c.i, dtype=np.int64), np.asarray(c.j, dtype=np.int64)
            touched[i] = True
            touched[j[j >= 0]] = True
            wall = np.unique(i[j == -1])
            free.append(1.0 - touched.mean())
            near = touched.copy()
            a, b = close_pairs(pos, radius, rbar)  # surface gap < R̄
            near[a] = True
            near[b] = True
            near |= half - np.hypot(pos[:, 0], pos[:, 1]) - radius < rbar
            airborne.append(1.0 - near.mean())
        else:
            touched[:] = True
        if vel_all is not None and omega != 0.0:
            v = np.asarray(vel_all[k][rows], dtype=np.float64)
            rigid = omega * np.stack([-pos[:, 1], pos[:, 0]], axis=1)
            dev = np.hypot(*(v - rigid).T)
            corot.append(float((dev < COROTATE_TOL * abs(omega) * half).mean()))
            if wall.size:
                x, y = pos[wall, 0], pos[wall, 1]
                r = np.hypot(x, y)
                vt = (x * v[wall, 1] - y * v[wall, 0]) / r
                ratios.append(vt / (omega * r))
        # Free surface: the top of the grains in contact, per column.
        sel = touched
        b = np.clip(((pos[sel, 0] + half) / width).astype(int), 0, nbins - 1)
        top = np.full(nbins, -np.inf)
        np.maximum.at(top, b, pos[sel, 1] + radius[sel])
        ok = np.isfinite(top)
        top_sum[ok] += top[ok]
        top_cnt[ok] += 1
    out["frames_used"] = int(frames.shape[0])
    if airborne:
        out["airborne_fraction"] = float(np.mean(airborne))
        out["contact_free_fraction"] = float(np.mean(free))
    if corot:
        out["corotating_fraction"] = float(np.mean(corot))
    if ratios:
        out["wall_speed_ratio"] = float(np.median(np.concatenate(ratios)))
    cm = np.mean(com, axis=0)
    out["com_radius_fraction"] = float(np.hypot(*cm) / half)
    angle, bow = _surface(top_sum, top_cnt, frames.shape[0], width, half)
    out["repose_angle_deg"], out["surface_bow"] = angle, bow
    return out


def _surface(top_sum: np.ndarray, top_cnt: np.ndarray, frames: int, width: float,
             half: float) -> tuple[float, float]:
    """Slope angle (deg) and bow of the time-averaged surface profile."""
    nan = float("nan")
    keep = top_cnt >= 0.5 * frames
    if keep.sum() < 5:
        return nan, nan
    x = -half + (np.arange(top_sum.shape[0]) + 0.5) * width
    x, h = x[keep], top_sum[keep] / top_cnt[keep]
    lo, hi = x.min(), x.max()
    mid = 0.5 * (lo + hi)

    def central(frac: float) -> tuple[np.ndarray, np.ndarray]:
        sel = np.abs(x - mid) <= 0.5 * frac * (hi - lo)
        return x[sel], h[sel]

    xa, ha = central(ANGLE_SPAN)
    xb, hb = central(BOW_SPAN)
    if xa.shape[0] < 4 or xb.shape[0] < 6:
        return nan, nan
    slope = np.polyfit(xa, ha, 1)[0]
    line, cubic = np.polyfit(xb, hb, 1), np.polyfit(xb, hb, 3)
    bow = np.abs(np.polyval(cubic, xb) - np.polyval(line, xb)).max() / float(xb.max() - xb.min())
    return float(np.degrees(np.arctan(slope))), float(bow)


def classify(m: dict[str, Any], omega: float) -> str:
    """The regime of a run from :func:`measure`'s metrics (rules in the module doc)."""

    def val(key: str) -> float:
        v = m.get(key)
        return float(v) if v is not None else math.nan

    if omega == 0.0:
        return "static"
    wall = val("wall_speed_ratio")
    if not math.isfinite(wall):
        return "unknown"
    if wall < SLIP_MAX:
        return "slipping"
    if val("corotating_fraction") >= CENTRIFUGE_COROTATING and \
            val("com_radius_fraction") < CENTRIFUGE_COM:
        return "centrifuging"
    if val("airborne_fraction") >= CATARACT_AIRBORNE:
        return "cataracting"
    if val("surface_bow") >= CASCADE_BOW:
        return "cascading"
    return "rolling"
