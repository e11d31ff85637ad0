"""The shape of the charge in a rotating drum: toe, shoulder, repose angle, expansion, cataracts.

Definitions, conventions and citations: docs/analysis.md, "Charge shape". In short, for one
frame (:class:`ChargeShape`), with every angle in degrees from the bottom of the drum, positive
towards the rising side (θ = atan2(s x, −y), s = sign Ω; a drum turning clockwise is mirrored):

- **toe and shoulder**: the grains with their centre within ``layer`` largest diameters of the
  shell are binned by θ; the solid fraction of each bin, smoothed over a few bins, is compared
  with ``threshold`` times its peak; the run of bins above it holding the most solid is the bed
  on the shell. Its rising end is the shoulder (where the bed leaves the shell), its falling end
  the toe (where it meets the shell again), interpolated linearly between bin centres;
- **dynamic angle of repose**: the slope of the free surface (:mod:`tmill.analysis.surface`),
  its height by column, fitted by a line over the middle part of the span from toe to shoulder;
- **bed expansion**: the area of the drum not in the free surface's air, against Σπr² of the
  grains over the solid fraction of a bed at rest;
- **airborne** grains have no contact at all (grains and walls alike); those above the free
  surface are **in flight**: their parabola under gravity along −y next meets the shell circle
  of radius D/2 − r_i at the **impact point**, on the bed when the charge covers the shell there
  (between toe and shoulder), on the bare shell otherwise.

A quantity a frame does not define (no grains in the shell layer, a bed covering the whole
shell: centrifuging, no grain in flight) is NaN. :class:`ChargeRecords` averages frames over a
run; :func:`charge_shape` reads a run file's frames. numpy (h5py for run files); cm, s,
degrees.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tmill.analysis.surface import FreeSurface, SurfaceRule, free_surface
from tmill.frame import Contacts, Frame
from tmill.io.runfile import RunFile
from tmill.scene import SceneConfig

__all__ = ["ChargeFrame", "ChargeOptions", "ChargeRecords", "ChargeShape", "DrumGeometry",
           "charge_shape", "shell_impact", "shell_profile", "toe_shoulder"]

#: The angle convention, as the summary states it.
CONVENTION = ("degrees from the bottom of the drum, positive towards the rising side "
              "(x > 0 for Ω > 0; mirrored for Ω < 0)")


@dataclass(frozen=True)
class DrumGeometry:
    """What the charge analysis needs of a scene: ``diameter`` D (cm), ``g`` (cm/s², along −y)
    and ``omega`` Ω (rad/s, counter-clockwise positive)."""

    diameter: float
    g: float
    omega: float = 0.0

    @classmethod
    def of(cls, scene: SceneConfig) -> DrumGeometry | None:
        """The drum of ``scene``; None for a scene without one."""
        if scene.mill is None:
            return None
        return cls(float(scene.mill.diameter), float(scene.gravity.g), float(scene.mill.omega))

    @property
    def sense(self) -> float:
        """+1 for a drum at rest or turning counter-clockwise, −1 clockwise (mirrored)."""
        return -1.0 if self.omega < 0.0 else 1.0


@dataclass(frozen=True)
class ChargeOptions:
    """Settings: ``layer`` the shell layer's thickness in largest grain diameters; ``bin_deg``
    the angular bins (degrees); ``smooth`` bins of the circular running mean (odd);
    ``threshold`` the fraction of the layer's peak solid fraction that counts as bed;
    ``min_layer_grains`` fewer grains in the layer leave toe and shoulder undefined;
    ``fit_middle`` the middle fraction of the toe–shoulder span used for the repose fit;
    ``rest_packing`` the solid fraction of the bed at rest; ``surface`` the free-surface grid
    (None: cells of R_min, margin R_min/2)."""

    layer: float = 2.0
    bin_deg: float = 5.0
    smooth: int = 3
    threshold: float = 0.5
    min_layer_grains: int = 10
    fit_middle: float = 0.5
    rest_packing: float = 0.82
    surface: SurfaceRule | None = None

    def __post_init__(self) -> None:
        for name in ("layer", "bin_deg"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"ChargeOptions.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("threshold", "fit_middle", "rest_packing"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"ChargeOptions.{name} must lie in (0, 1]")
        if self.smooth < 1 or self.smooth % 2 == 0:
            raise ValueError(f"ChargeOptions.smooth must be an odd count ≥ 1, got {self.smooth}")

    def surface_rule(self, radius: np.ndarray) -> SurfaceRule:
        """The free-surface rule for grains of ``radius`` (N,) cm. Cells of R_min, not the
        default R_min/2: the fit needs no finer heights, and it is four times faster; the
        near-surface layer is not used here, so it is one cell thin (less to dilate)."""
        r_min = float(np.min(radius))
        rule = self.surface or SurfaceRule(depth=r_min, cell=r_min, margin=0.5 * r_min)
        return rule.resolved(radius)


@dataclass(frozen=True)
class ChargeFrame:
    """The charge shape of one frame (module docstring). Angles in degrees (the convention of
    :data:`CONVENTION`), ``bed_area`` in cm², fractions dimensionless; NaN where undefined.

    ``centrifuged``: the bed covers the whole shell (toe and shoulder NaN); ``layer_fraction``
    (B,) the smoothed solid fraction of the shell layer at the bin centres ``bin_centres`` (B,)
    deg; ``impact_deg`` (K,) the impact angle of each grain in flight; ``impact_on_bed`` (K,)
    1.0 where it lands on the charge, 0.0 on the bare shell, NaN where toe or shoulder is."""

    toe_deg: float
    shoulder_deg: float
    centrifuged: bool
    repose_deg: float
    bed_area: float
    solid_fraction: float
    expansion: float
    airborne_fraction: float
    flight_fraction: float
    impact_deg: np.ndarray = field(repr=False)
    impact_on_bed: np.ndarray = field(repr=False)
    bin_centres: np.ndarray = field(repr=False)
    layer_fraction: np.ndarray = field(repr=False)


def shell_profile(position: np.ndarray, radius: np.ndarray, half_width: float, width: float,
                  bin_deg: float, smooth: int = 1) -> tuple[np.ndarray, np.ndarray, int]:
    """Solid fraction of the shell layer by angle: the grains at ``position`` (N, 2) cm (already
    mirrored to a CCW drum) with ``radius`` (N,) cm whose centre lies within ``width`` cm of the
    shell (radius ``half_width``), Σπr² of each ``bin_deg`` bin over its sector of the layer,
    running mean over ``smooth`` bins. Returns bin centres (B,) deg, fractions (B,), grains."""
    nb = max(1, int(round(360.0 / bin_deg)))
    step = 360.0 / nb
    centres = -180.0 + (np.arange(nb) + 0.5) * step
    dist = np.hypot(position[:, 0], position[:, 1])
    keep = np.isfinite(dist) & (half_width - dist <= width)
    theta = np.degrees(np.arctan2(position[keep, 0], -position[keep, 1]))
    k = np.clip(((theta + 180.0) // step).astype(np.int64), 0, nb - 1)
    inner = max(0.0, half_width - width)
    sector = 0.5 * math.radians(step) * (half_width ** 2 - inner ** 2)
    phi = np.bincount(k, math.pi * radius[keep] ** 2, nb) / sector
    if smooth > 1:  # a circular running mean: the shell has no ends
        h = smooth // 2
        padded = np.concatenate([phi[-h:], phi, phi[:h]])
        phi = np.convolve(padded, np.full(smooth, 1.0 / smooth), mode="valid")
    return centres, phi, int(keep.sum())


def toe_shoulder(centres: np.ndarray, phi: np.ndarray,
                 threshold: float) -> tuple[float, float, bool]:
    """Toe and shoulder (deg) of a shell-layer profile (:func:`shell_profile`): the ends of the
    circular run of bins with ``phi`` ≥ ``threshold`` × max holding the most solid, the crossing
    of that level interpolated between bin centres. Returns (toe, shoulder, centrifuged); NaN
    angles for an empty layer or one covered all round (centrifuged True)."""
    peak = float(phi.max()) if phi.size else 0.0
    if not peak > 0.0:
        return math.nan, math.nan, False
    level = threshold * peak
    on = phi >= level
    if on.all():
        return math.nan, math.nan, True
    nb, step = phi.size, 360.0 / phi.size
    shift = int(np.argmin(on))  # start the scan at a bin off the bed, so no run wraps
    order = (np.arange(nb) + shift) % nb
    best, best_sum, a = (0, 0), -1.0, None
    for pos, k in enumerate(np.append(order, order[0])):
        if on[k] and a is None:
            a = pos
        elif not on[k] and a is not None:
            total = float(phi[order[a:pos]].sum())
            if total > best_sum:
                best, best_sum = (a, pos - 1), total
            a = None
    first, last = order[best[0]], order[best[1]]
    before, after = (first - 1) % nb, (last + 1) % nb
    toe = centres[first] - step * (phi[first] - level) / (phi[first] - phi[before])
    shoulder = centres[last] + step * (phi[last] - level) / (phi[last] - phi[after])
    return float(_wrap(toe)), float(_wrap(shoulder)), False


def _wrap(deg: float | np.ndarray) -> Any:
    """Angles (deg) into (−180, 180]."""
    return 180.0 - np.mod(180.0 - np.asarray(deg, dtype=np.float64), 360.0)


def surface_heights(fs: FreeSurface) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per grid column (B,): centre x (cm), the height (cm) of the lower edge of its lowest air
    cell (NaN: no air), and whether bed cells lie below it (the free surface proper)."""
    b = fs.bins
    x = -fs.half_width + (np.arange(b) + 0.5) * fs.cell
    has = fs.air.any(axis=0)
    first = np.argmax(fs.air, axis=0)
    below = np.arange(b)[:, None] < first[None, :]
    bed_below = (fs.bed & below).any(axis=0) & has
    h = np.where(has, -fs.half_width + first * fs.cell, np.nan)
    return x, h, bed_below


def repose_angle(x: np.ndarray, h: np.ndarray, valid: np.ndarray, toe_x: float, shoulder_x: float,
                 middle: float) -> float:
    """Slope (deg, positive rising towards the shoulder) of a line fitted to the surface heights
    ``h`` (B,) cm at columns ``x`` (B,) cm where ``valid``, over the middle ``middle`` of the
    span from ``toe_x`` to ``shoulder_x`` (cm); NaN with fewer than 3 columns there."""
    if not (math.isfinite(toe_x) and math.isfinite(shoulder_x)) or shoulder_x <= toe_x:
        return math.nan
    pad = 0.5 * (1.0 - middle) * (shoulder_x - toe_x)
    use = valid & (x >= toe_x + pad) & (x <= shoulder_x - pad)
    if int(use.sum()) < 3:
        return math.nan
    slope = np.polyfit(x[use], h[use], 1)[0]
    return math.degrees(math.atan(float(slope)))


def shell_impact(position: np.ndarray, velocity: np.ndarray, g: float,
                 shell: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where ballistic grains next meet the shell: grains at ``position`` (K, 2) cm with
    ``velocity`` (K, 2) cm/s under gravity ``g`` (cm/s², along −y), their centres reaching the
    circle of radius ``shell`` (K,) cm (D/2 − r_i). Returns the time (K,) s and the point
    (K, 2) cm; NaN for a grain outside its circle or one that never reaches it (at rest, g = 0).

    |p(t)|² = R² with p(t) = p₀ + v t − ½ g t² ŷ is the quartic g²/4 t⁴ − g v_y t³ +
    (v² − g y₀) t² + 2 p₀·v t + |p₀|² − R² = 0; its smallest positive real root (companion-matrix
    eigenvalues, polished by Newton steps) is the hit."""
    p = np.asarray(position, dtype=np.float64).reshape(-1, 2)
    v = np.asarray(velocity, dtype=np.float64).reshape(-1, 2)
    big_r = np.broadcast_to(np.asarray(shell, dtype=np.float64), p.shape[:1])
    c = np.stack([np.full(len(p), 0.25 * g * g), -g * v[:, 1],
                  (v * v).sum(1) - g * p[:, 1], 2.0 * (p * v).sum(1),
                  (p * p).sum(1) - big_r ** 2], axis=1)  # (K, 5), highest power first
    t = _first_positive_root(c) if g > 0.0 else _line_root(c[:, 2:])
    t = np.where(c[:, 4] < 0.0, t, np.nan)
    for _ in range(2):  # Newton polish of the eigenvalue roots (quartic, or the quadratic)
        f = np.polyval(c.T, t) if g > 0.0 else (c[:, 2] * t + c[:, 3]) * t + c[:, 4]
        df = (((4 * c[:, 0] * t + 3 * c[:, 1]) * t + 2 * c[:, 2]) * t + c[:, 3] if g > 0.0
              else 2 * c[:, 2] * t + c[:, 3])
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(np.abs(df) > 0.0, t - f / df, t)
    point = p + v * t[:, None] - np.stack([np.zeros_like(t), 0.5 * g * t * t], axis=1)
    return t, point


def _first_positive_root(c: np.ndarray) -> np.ndarray:
    """(K,) the smallest positive real root of each quartic ``c`` (K, 5), NaN if none."""
    if len(c) == 0:
        return np.zeros(0)
    comp = np.zeros((len(c), 4, 4))
    comp[:, 0, :] = -c[:, 1:] / c[:, :1]
    comp[:, 1, 0] = comp[:, 2, 1] = comp[:, 3, 2] = 1.0
    roots = np.linalg.eigvals(comp)
    scale = np.maximum(np.abs(roots), 1e-300)
    real = (np.abs(roots.imag) <= 1e-7 * scale) & (roots.real > 0.0)
    t = np.where(real, roots.real, np.inf).min(axis=1)
    return np.where(np.isfinite(t), t, np.nan)


def _line_root(c: np.ndarray) -> np.ndarray:
    """(K,) the positive root of a t² + b t + c0 = 0 (rows of ``c``) with c0 < 0: a straight
    flight without gravity; NaN for a grain at rest."""
    a, b, c0 = c[:, 0], c[:, 1], c[:, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(a > 0.0, (-b + np.sqrt(b * b - 4.0 * a * c0)) / (2.0 * a), np.nan)


def untouched(contacts: Contacts, n: int) -> np.ndarray:
    """(N,) bool: grains without any contact in ``contacts`` (grain or wall partner)."""
    touched = np.zeros(n, dtype=bool)
    touched[np.asarray(contacts.i, dtype=np.int64)] = True
    j = np.asarray(contacts.j, dtype=np.int64)
    touched[j[j >= 0]] = True
    return ~touched


def _in_arc(theta: np.ndarray, toe: float, shoulder: float) -> np.ndarray:
    """(K,) float: 1.0 where ``theta`` (deg) lies on the arc from ``toe`` counter-clockwise to
    ``shoulder`` (the shell under the charge), 0.0 off it, NaN without toe or shoulder."""
    if not (math.isfinite(toe) and math.isfinite(shoulder)):
        return np.full(theta.shape, np.nan)
    return (np.mod(theta - toe, 360.0) <= np.mod(shoulder - toe, 360.0)).astype(np.float64)


class ChargeShape:
    """The charge shape of single frames (compute-object style: configure, then ``compute``).

    ``drum``: a :class:`DrumGeometry` or a scene with a drum; ``options``:
    :class:`ChargeOptions`; ``contacts``: whether the frames' contact lists were recorded
    (``[output] contacts``). Without them every grain would look airborne, so the airborne and
    in-flight fractions and the impacts are NaN (empty) instead.
    """

    def __init__(self, drum: DrumGeometry | SceneConfig, options: ChargeOptions | None = None,
                 contacts: bool = True) -> None:
        geometry = drum if isinstance(drum, DrumGeometry) else DrumGeometry.of(drum)
        if geometry is None:
            raise ValueError("ChargeShape needs a drum: the scene has no [mill]")
        self.drum = geometry
        self.options = options or ChargeOptions()
        self.contacts = bool(contacts)

    def compute(self, frame: Frame) -> ChargeFrame:
        """The charge shape of ``frame`` (module docstring)."""
        opt, half = self.options, 0.5 * self.drum.diameter
        mirror = np.array([self.drum.sense, 1.0])
        pos = np.asarray(frame.position, dtype=np.float64).reshape(-1, 2) * mirror
        rad = np.asarray(frame.radius, dtype=np.float64)
        if rad.size == 0:  # every grain ground to fines
            nan, none = math.nan, np.zeros(0)
            return ChargeFrame(toe_deg=nan, shoulder_deg=nan, centrifuged=False, repose_deg=nan,
                               bed_area=nan, solid_fraction=nan, expansion=nan,
                               airborne_fraction=nan, flight_fraction=nan, impact_deg=none,
                               impact_on_bed=none, bin_centres=none, layer_fraction=none)
        width = opt.layer * 2.0 * float(rad.max())
        centres, phi, count = shell_profile(pos, rad, half, width, opt.bin_deg, opt.smooth)
        toe, shoulder, spun = (toe_shoulder(centres, phi, opt.threshold)
                               if count >= opt.min_layer_grains else (math.nan, math.nan, False))
        fs = free_surface(pos, rad, half, opt.surface_rule(rad))
        x, h, valid = surface_heights(fs)
        arc_x = half * np.sin(np.radians([toe, shoulder]))  # where toe and shoulder lie in x
        repose = repose_angle(x, h, valid, float(arc_x[0]), float(arc_x[1]), opt.fit_middle)
        area, solid, expansion = self._bed(fs, rad)
        airborne, flight, impact, on_bed = self._flight(frame, pos, rad, fs, h, toe, shoulder)
        return ChargeFrame(toe_deg=toe, shoulder_deg=shoulder, centrifuged=spun,
                           repose_deg=repose, bed_area=area, solid_fraction=solid,
                           expansion=expansion, airborne_fraction=airborne,
                           flight_fraction=flight, impact_deg=impact, impact_on_bed=on_bed,
                           bin_centres=centres, layer_fraction=phi)

    def _bed(self, fs: FreeSurface, radius: np.ndarray) -> tuple[float, float, float]:
        """Area (cm²) of the drum's interior outside the air, the grains' solid fraction of it,
        and the expansion φ_rest / φ."""
        c = -fs.half_width + (np.arange(fs.bins) + 0.5) * fs.cell
        inside = np.hypot(c[None, :], c[:, None]) < fs.half_width
        area = float((inside & ~fs.air).sum()) * fs.cell ** 2
        if not area > 0.0:
            return math.nan, math.nan, math.nan
        solid = float(np.sum(math.pi * radius ** 2)) / area
        return area, solid, self.options.rest_packing / solid

    def _flight(self, frame: Frame, pos: np.ndarray, rad: np.ndarray, fs: FreeSurface,
                h: np.ndarray, toe: float, shoulder: float
                ) -> tuple[float, float, np.ndarray, np.ndarray]:
        """Airborne and in-flight fractions, and the impact angle (K,) deg and on-bed flag (K,)
        of each grain in flight (``pos`` mirrored; ``h`` the columns' lowest air heights)."""
        n = len(rad)
        if not self.contacts or n == 0:
            return math.nan, math.nan, np.zeros(0), np.zeros(0)
        free = untouched(frame.contacts, n)
        col = np.clip(((pos[:, 0] + fs.half_width) // fs.cell).astype(np.int64), 0, fs.bins - 1)
        with np.errstate(invalid="ignore"):
            flying = free & (pos[:, 1] > h[col])  # NaN height (no air in the column): False
        if frame.velocity is None or not flying.any():
            return float(free.mean()), float(flying.mean()), np.zeros(0), np.zeros(0)
        vel = np.asarray(frame.velocity, dtype=np.float64).reshape(-1, 2)[flying]
        vel = vel * np.array([self.drum.sense, 1.0])
        _t, point = shell_impact(pos[flying], vel, self.drum.g,
                                 0.5 * self.drum.diameter - rad[flying])
        hit = np.isfinite(point).all(axis=1)
        theta = np.degrees(np.arctan2(point[hit, 0], -point[hit, 1]))
        return float(free.mean()), float(flying.mean()), theta, _in_arc(theta, toe, shoulder)


def _circular(deg: np.ndarray) -> tuple[float, float]:
    """Circular mean (deg, in (−180, 180]) and circular standard deviation √(−2 ln R̄) (deg) of
    the finite ``deg``; NaN for none."""
    a = np.radians(deg[np.isfinite(deg)])
    if a.size == 0:
        return math.nan, math.nan
    s, c = float(np.sin(a).mean()), float(np.cos(a).mean())
    rbar = min(1.0, math.hypot(s, c))
    spread = math.degrees(math.sqrt(-2.0 * math.log(rbar))) if rbar > 0.0 else math.inf
    return float(_wrap(math.degrees(math.atan2(s, c)))), spread


def _mean_std(x: np.ndarray) -> tuple[float, float]:
    """Mean and standard deviation over the finite values of ``x``; NaN for none."""
    x = x[np.isfinite(x)]
    return (float(x.mean()), float(x.std())) if x.size else (math.nan, math.nan)


class ChargeRecords:
    """The charge shape of a run's frames, fed one :class:`~tmill.frame.Frame` at a time with
    :meth:`add`, averaged by :meth:`summary`. ``shape`` None (a scene without a drum) records
    nothing, and the summary is None."""

    #: Per-frame series of :meth:`per_frame`: column name → :class:`ChargeFrame` field.
    SERIES = {"toe_angle_deg": "toe_deg", "shoulder_angle_deg": "shoulder_deg",
              "repose_angle_deg": "repose_deg", "bed_expansion": "expansion",
              "airborne_fraction": "airborne_fraction"}

    def __init__(self, shape: ChargeShape | None) -> None:
        self.shape = shape
        self.frames: list[ChargeFrame] = []
        self.velocity_recorded = True

    @classmethod
    def of(cls, scene: SceneConfig, contacts: bool = True,
           options: ChargeOptions | None = None) -> ChargeRecords:
        """Records for runs of ``scene`` (none without a drum); ``contacts``: recorded."""
        drum = DrumGeometry.of(scene)
        return cls(None if drum is None else ChargeShape(drum, options, contacts))

    def add(self, frame: Frame) -> ChargeFrame | None:
        """Compute and keep the charge shape of ``frame``; returns it (None without a drum)."""
        if self.shape is None:
            return None
        self.velocity_recorded &= frame.velocity is not None
        result = self.shape.compute(frame)
        self.frames.append(result)
        return result

    def series(self, name: str) -> np.ndarray:
        """(F,) the :class:`ChargeFrame` field ``name`` of every frame added."""
        return np.array([getattr(f, name) for f in self.frames], dtype=np.float64)

    def per_frame(self) -> dict[str, np.ndarray]:
        """Columns of the per-frame table (:data:`SERIES`); {} without a drum."""
        if self.shape is None:
            return {}
        return {col: self.series(name) for col, name in self.SERIES.items()}

    def summary(self) -> dict[str, Any] | None:
        """Time averages over the frames added, with the spread over frames (docs/analysis.md,
        "Charge shape"); None without a drum."""
        if self.shape is None:
            return None
        opt, shape = self.shape.options, self.shape
        toe, toe_sd = _circular(self.series("toe_deg"))
        shoulder, shoulder_sd = _circular(self.series("shoulder_deg"))
        repose, repose_sd = _mean_std(self.series("repose_deg"))
        expansion, expansion_sd = _mean_std(self.series("expansion"))
        airborne, airborne_sd = _mean_std(self.series("airborne_fraction"))
        impacts = np.concatenate([f.impact_deg for f in self.frames] or [np.zeros(0)])
        on_bed = np.concatenate([f.impact_on_bed for f in self.frames] or [np.zeros(0)])
        angle, angle_sd = _circular(impacts)
        on_bed_mean = _mean_std(on_bed)[0]
        frames = len(self.frames)
        cataracts = shape.contacts and self.velocity_recorded
        return {
            "convention": CONVENTION, "frames": frames,
            "frames_with_toe_and_shoulder": int(np.sum(np.isfinite(self.series("toe_deg"))
                                                       & np.isfinite(self.series("shoulder_deg")))),
            "centrifuged_fraction": float(np.mean(self.series("centrifuged"))) if frames else None,
            "toe_angle_deg": toe, "toe_angle_std": toe_sd,
            "shoulder_angle_deg": shoulder, "shoulder_angle_std": shoulder_sd,
            "repose_angle_deg": repose, "repose_angle_std": repose_sd,
            "bed_area": _mean_std(self.series("bed_area"))[0],
            "bed_solid_fraction": _mean_std(self.series("solid_fraction"))[0],
            "bed_expansion": expansion, "bed_expansion_std": expansion_sd,
            "airborne_fraction": airborne, "airborne_fraction_std": airborne_sd,
            "flight_fraction": _mean_std(self.series("flight_fraction"))[0],
            "impacts": int(impacts.size) if cataracts else None,
            "impact_angle_deg": angle, "impact_angle_std": angle_sd,
            "impact_on_bed_fraction": on_bed_mean,
            "impact_on_shell_fraction": 1.0 - on_bed_mean,
            "contacts_recorded": shape.contacts, "velocity_recorded": self.velocity_recorded,
            "settings": {"shell_layer_diameters": opt.layer, "bin_deg": opt.bin_deg,
                         "smooth_bins": opt.smooth, "threshold": opt.threshold,
                         "fit_middle": opt.fit_middle, "rest_packing": opt.rest_packing},
        }


def charge_shape(run: RunFile | str | os.PathLike, start: int = 0, stop: int | None = None,
                 stride: int = 1, options: ChargeOptions | None = None) -> ChargeRecords:
    """The charge shape of frames ``start:stop:stride`` of ``run`` (a :class:`RunFile` or a
    path), averaged in the returned :class:`ChargeRecords`. A run without contacts gives NaN
    airborne fractions and no impacts; one without velocities no impacts."""
    rf = run if isinstance(run, RunFile) else RunFile(run)
    try:
        records = ChargeRecords.of(rf.scene, rf.has_contacts, options)
        for k in range(rf.n_frames)[start:stop:max(1, int(stride))]:
            records.add(rf.frame(k))
    finally:
        if rf is not run:
            rf.close()
    return records
