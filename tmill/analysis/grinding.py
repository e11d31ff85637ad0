"""Grinding kinetics of a run whose grains break (``[breakage]``): what a comminution engineer
fits a population-balance model to.

Austin's first-order grinding model (Austin, Klimpel & Luckie 1984, *Process Engineering of Size
Reduction: Ball Milling*, SME, ch. 3–4) for the mass m_i in size class i,

    dm_i/dt = −S_i m_i + Σ_{j<i} b_ij S_j m_j,

needs the **specific breakage rates** S_i (1/s) and the **breakage function** b_ij (the mass
fraction of what breaks out of class j that lands in class i; cumulative B_ij = Σ_{k≥i} b_kj).
This module measures them from a run's frames and breakage events (numpy only):

- **Size classes** (:class:`SizeClasses`) are by **radius**, in cm: a geometric series of ratio
  √2 (Austin's sieve series; a disc's mass ∝ r², so a half moves one class down) from √ratio ×
  the largest radius (which so sits mid-class, its pieces off the edges) to the scene's
  ``min_radius``: edges x_0 > … > x_n; class i (0-based, top first: Austin's class i + 1) is
  [x_{i+1}, x_i), the **fines** class n below min_radius (the fines, and any grain that small).
- **Product size distribution**: per frame the mass in each class (fines: ``fines_mass``), the
  cumulative fraction passing each edge and the mass median radius r50, linear in ln r between
  the edges as a sieve curve is read (NaN when the fines alone hold half the mass).
- **S_i, primary (events)**: the rate of breakage of the mass present, S_i = (parent mass of the
  class broken in the window) / ∫ m_i dt, the integral the trapezoid of the analysed frames. For
  grains of one mass this is the maximum-likelihood rate of a Poisson process (events over
  exposure), so its relative standard error is 1/√(events) (Austin et al. 1984, ch. 4, the
  "rate of breakage of material present"). It counts every broken parent, also a piece that
  stays in class i (b_ii, :attr:`BreakageMatrix.b` diagonal); Austin's rate *out of* class i
  is S_i (1 − b_ii) (:attr:`Grinding.rate_out`).
- **S_i, check (fit)**: the first-order disappearance plot, ln(m_i°(t)/m_i°(t0)) = −S_i (t − t0)
  of the surviving original mass m_i° (grains whose id existed at the first analysed frame, by
  their class then), a least-squares line through the origin with its standard error from the
  residuals (correlated in time: the error understates). For the top class, which only its
  own pieces can re-enter (b_11), m_1° is Austin's standard batch test.
- **B_ij, b_ij** from the events: for parents of class j, their pieces' mass by class (fines
  last), over all pieces' mass; with the events per parent class.
- **Events per revolution**: events / (|Ω| (t_last − t_first) / 2π), overall and per parent
  class, and the cumulative count per frame.

The summary reports the event-based S_i as ``rate`` (the text's "S_i" line) and the fit as
``rate_fit`` ("fit" on the same line); the figures draw both. Pieces are classed by the radius
they are simulated at (placed inside the parent: tmill.scene.fragments), the radius the frames
and the events record. Units cgs: cm, s, g; rates 1/s.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tmill.errors import RunFileError
from tmill.frame import Breakages

__all__ = ["SQRT2", "BreakageMatrix", "EventCounts", "Grinding", "GrindingAnalysis",
           "GrindingHistory", "GrindingOptions", "SizeClasses", "SizeDistribution",
           "SpecificRates", "format_grinding", "grinding", "grinding_applies", "grinding_summary",
           "history_of", "median_size", "passing", "trapezoid"]

SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class SizeClasses:
    """Radius classes: ``edges`` (n+1,) cm strictly descending, x_0 > … > x_n; class i is
    [x_{i+1}, x_i), the fines class n is r < x_n (the scene's min_radius)."""

    edges: np.ndarray

    def __post_init__(self) -> None:
        e = np.asarray(self.edges, dtype=np.float64)
        if e.ndim != 1 or len(e) < 2 or not (e[-1] > 0.0) or np.any(np.diff(e) >= 0.0):
            raise ValueError("size-class edges must be ≥ 2 positive radii, strictly descending")
        object.__setattr__(self, "edges", e)

    @classmethod
    def geometric(cls, r_max: float, r_min: float, ratio: float = SQRT2) -> SizeClasses:
        """Edges r_max √ratio, r_max/√ratio, … while above ``r_min`` (cm), then ``r_min``."""
        if not ratio > 1.0 or not 0.0 < r_min < r_max:
            raise ValueError(f"need ratio > 1 and 0 < r_min < r_max (got {ratio}, {r_min}, "
                             f"{r_max})")
        top = r_max * math.sqrt(ratio)
        k = math.ceil(math.log(top / r_min) / math.log(ratio) - 1e-9)  # edges above r_min
        edges = top / ratio ** np.arange(k)
        return cls(np.append(edges[edges > r_min * (1.0 + 1e-9)], r_min))

    @property
    def n(self) -> int:
        """Size classes (the fines class is index n)."""
        return len(self.edges) - 1

    @property
    def upper(self) -> np.ndarray:
        return self.edges[:-1]  # (n,) cm

    @property
    def lower(self) -> np.ndarray:
        return self.edges[1:]  # (n,) cm

    @property
    def centre(self) -> np.ndarray:
        """(n,) cm: each size class's geometric middle √(x_i x_{i+1})."""
        return np.sqrt(self.upper * self.lower)

    @property
    def min_radius(self) -> float:
        return float(self.edges[-1])

    def classify(self, radius: np.ndarray) -> np.ndarray:
        """(K,) int64: the class of each radius (K,) cm, n for the fines; a radius at or above
        the top edge is a ValueError (the classes do not span the run)."""
        r = np.asarray(radius, dtype=np.float64)
        below = np.searchsorted(self.edges[::-1], r, side="right")  # edges ≤ r
        if np.any(below > self.n):
            raise ValueError(f"a radius {r.max():.4g} cm lies above the top class edge "
                             f"{self.edges[0]:.4g} cm")
        return (self.n - below).astype(np.int64)


@dataclass(frozen=True)
class GrindingHistory:
    """The input of :func:`grinding`: F analysed frames and the E breakage events between them.

    Per frame f: ``time`` (F,) s, ``ids``, ``radius`` (cm), ``mass`` (g) of its grains (tuples
    of (N_f,) arrays), ``fines_mass`` (F,) g cumulative; ``events`` the events after frame 0
    and by frame F−1; ``event_frame`` (E,)
    the frame (1..F−1) by which each had happened; ``omega`` the drum's rad/s (0: no drum)."""

    time: np.ndarray
    ids: tuple[np.ndarray, ...]
    radius: tuple[np.ndarray, ...]
    mass: tuple[np.ndarray, ...]
    fines_mass: np.ndarray
    events: Breakages
    event_frame: np.ndarray
    omega: float = 0.0


@dataclass(frozen=True)
class SizeDistribution:
    """Per frame (F rows): ``mass`` (F, n+1) g by class, fines last; ``total`` (F,) g;
    ``passing`` (F, n+1) the mass fraction below each edge x_0 … x_n (fines included);
    ``median`` (F,) cm the mass median radius r50."""

    time: np.ndarray
    mass: np.ndarray
    total: np.ndarray
    passing: np.ndarray
    median: np.ndarray

    @property
    def top_fraction(self) -> np.ndarray:
        return self.mass[:, 0] / self.total  # (F,) the top class's share of the mass

    @property
    def fines_fraction(self) -> np.ndarray:
        return self.mass[:, -1] / self.total  # (F,) the fines' share


@dataclass(frozen=True)
class SpecificRates:
    """Per size class (n,): event-based ``rate`` S_i (1/s) ± ``rate_err`` (S_i/√events; NaN
    without events), ``events``, ``broken_mass`` (g), ``exposure`` ∫m_i dt (g s); the
    disappearance fit's ``fit_rate`` ± ``fit_rate_err`` (1/s) over ``fit_frames`` frames;
    ``original_mass`` (F, n) g the surviving original mass m_i° per frame."""

    rate: np.ndarray
    rate_err: np.ndarray
    events: np.ndarray
    broken_mass: np.ndarray
    exposure: np.ndarray
    fit_rate: np.ndarray
    fit_rate_err: np.ndarray
    fit_frames: np.ndarray
    original_mass: np.ndarray


@dataclass(frozen=True)
class BreakageMatrix:
    """``b`` (n+1, n): b[i, j] the mass fraction of the pieces of parents in class j that lies
    in class i (fines: row n); ``cumulative`` (n+1, n): B[i, j] = Σ_{k≥i} b[k, j], the fraction
    below the upper edge of class i (1 for i ≤ j); NaN columns for classes without events;
    ``events`` (n,) and ``parent_mass`` (n,) g per parent class."""

    b: np.ndarray
    cumulative: np.ndarray
    events: np.ndarray
    parent_mass: np.ndarray


@dataclass(frozen=True)
class EventCounts:
    """``total`` events over ``revolutions`` of the drum (NaN without one), ``per_revolution``,
    ``per_class`` (n,) events per revolution by parent class, ``cumulative`` (F,) the events
    by each frame (0 at the first)."""

    total: int
    revolutions: float
    per_revolution: float
    per_class: np.ndarray
    cumulative: np.ndarray


@dataclass(frozen=True)
class Grinding:
    """What :func:`grinding` measured (module docstring), over ``duration_s`` (s)."""

    classes: SizeClasses
    distribution: SizeDistribution
    rates: SpecificRates
    breakage: BreakageMatrix
    events: EventCounts
    duration_s: float
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def rate_out(self) -> np.ndarray:
        """(n,) 1/s: Austin's rate of breakage out of each class, S_i (1 − b_ii)."""
        selfb = np.nan_to_num(np.diagonal(self.breakage.b))
        return self.rates.rate * (1.0 - selfb)


def trapezoid(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """∫ y dt over (F,) times ``t`` of ``y`` (F, ...) by the trapezoid rule (numpy < 2 lacks
    ``np.trapezoid``); 0 for one frame."""
    y, t = np.asarray(y, dtype=np.float64), np.asarray(t, dtype=np.float64)
    dt = np.diff(t).reshape((-1,) + (1,) * (y.ndim - 1))
    return np.sum(0.5 * (y[1:] + y[:-1]) * dt, axis=0)


def passing(mass: np.ndarray) -> np.ndarray:
    """(F, n+1): the mass fraction below each edge x_0 … x_n from ``mass`` (F, n+1) g by
    class (fines last): Σ_{k≥i} m_k / Σ m."""
    m = np.asarray(mass, dtype=np.float64)
    below = np.cumsum(m[:, ::-1], axis=1)[:, ::-1]
    return below / below[:, :1]


def median_size(classes: SizeClasses, passing_: np.ndarray, q: float = 0.5) -> np.ndarray:
    """(F,) cm: the radius that ``q`` of the mass passes, from ``passing_`` (F, n+1) at the
    edges, linear in ln r between them (how a sieve curve is read); NaN where the fines alone
    hold ≥ q (the size lies below min_radius)."""
    p = np.atleast_2d(np.asarray(passing_, dtype=np.float64))
    ln_x = np.log(classes.edges)
    out = np.full(p.shape[0], np.nan)
    for f, row in enumerate(p):
        if row[-1] >= q:
            continue
        k = int(np.argmax(row < q))  # first edge (from the top) that less than q passes
        lo, hi = row[k], row[k - 1]  # passing at x_k (< q) and at x_{k−1} (≥ q)
        w = (q - lo) / (hi - lo)
        out[f] = math.exp(ln_x[k] + w * (ln_x[k - 1] - ln_x[k]))
    return out


def _disappearance_fit(t: np.ndarray, m: np.ndarray) -> tuple[float, float, int]:
    """Slope −S of ln(m/m0) on t − t0 through the origin over the frames with m > 0: (S, its
    standard error from the residuals, frames used); NaN where fewer than two frames."""
    keep = m > 0.0
    if not keep[0] or keep.sum() < 2:
        return math.nan, math.nan, int(keep.sum())
    tau, y = (t - t[0])[keep], np.log(m[keep] / m[0])
    stt = float(np.sum(tau * tau))
    slope = float(np.sum(tau * y)) / stt
    dof = int(keep.sum()) - 2  # the origin point carries no information, the slope takes one
    err = math.sqrt(float(np.sum((y - slope * tau) ** 2)) / dof / stt) if dof > 0 else math.nan
    return -slope, err, int(keep.sum())


def _distribution(h: GrindingHistory, c: SizeClasses) -> SizeDistribution:
    mass = np.zeros((len(h.time), c.n + 1))
    for f, (r, m) in enumerate(zip(h.radius, h.mass, strict=True)):
        mass[f] = np.bincount(c.classify(r), weights=m, minlength=c.n + 1)
    mass[:, -1] += np.asarray(h.fines_mass, dtype=np.float64)
    p = passing(mass)
    return SizeDistribution(time=np.asarray(h.time, dtype=np.float64), mass=mass,
                            total=mass.sum(axis=1), passing=p, median=median_size(c, p))


def _original_mass(h: GrindingHistory, c: SizeClasses) -> np.ndarray:
    """(F, n) g: per frame the mass of the grains of frame 0, by their class at frame 0."""
    order = np.argsort(h.ids[0])
    ids0, cls0 = np.asarray(h.ids[0])[order], c.classify(h.radius[0])[order]
    out = np.zeros((len(h.time), c.n))
    for f, (ids, m) in enumerate(zip(h.ids, h.mass, strict=True)):
        at = np.minimum(np.searchsorted(ids0, ids), max(len(ids0) - 1, 0))
        old = (ids0[at] == ids) if len(ids0) else np.zeros(len(ids), dtype=bool)
        cls = cls0[at[old]]
        keep = cls < c.n  # an original grain below min_radius counts with the fines
        out[f] = np.bincount(cls[keep], weights=np.asarray(m)[old][keep], minlength=c.n)[:c.n]
    return out


def _rates(h: GrindingHistory, c: SizeClasses, d: SizeDistribution,
           parent: np.ndarray) -> SpecificRates:
    n = c.n
    events = np.bincount(parent, minlength=n + 1)[:n]
    broken = np.bincount(parent, weights=h.events.parent_mass, minlength=n + 1)[:n]
    exposure = trapezoid(d.mass[:, :n], d.time)
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = np.where(exposure > 0.0, broken / exposure, np.nan)
        err = np.where(events > 0, rate / np.sqrt(events), np.nan)  # Poisson counting
    orig = _original_mass(h, c)
    fits = [_disappearance_fit(d.time, orig[:, i]) for i in range(n)]
    return SpecificRates(rate=rate, rate_err=err, events=events, broken_mass=broken,
                         exposure=exposure, fit_rate=np.array([f[0] for f in fits]),
                         fit_rate_err=np.array([f[1] for f in fits]),
                         fit_frames=np.array([f[2] for f in fits], dtype=np.int64),
                         original_mass=orig)


def _breakage_matrix(h: GrindingHistory, c: SizeClasses, parent: np.ndarray) -> BreakageMatrix:
    n, ev = c.n, h.events
    grains = np.asarray(ev.piece_id) >= 0  # the fines' pieces are booked by the event's fines
    pe = np.asarray(ev.piece_event)[grains]
    product = np.zeros((n + 1, n))
    np.add.at(product, (c.classify(np.asarray(ev.piece_radius)[grains]), parent[pe]),
              np.asarray(ev.piece_mass)[grains])
    np.add.at(product[n], parent, np.asarray(ev.fines_mass, dtype=np.float64))
    with np.errstate(divide="ignore", invalid="ignore"):
        b = product / product.sum(axis=0)  # NaN columns: no parent of that class broke
    return BreakageMatrix(b=b, cumulative=np.cumsum(b[::-1], axis=0)[::-1],
                          events=np.bincount(parent, minlength=n + 1)[:n],
                          parent_mass=np.bincount(parent, weights=ev.parent_mass,
                                                  minlength=n + 1)[:n])


def _event_counts(h: GrindingHistory, parent: np.ndarray, n: int) -> EventCounts:
    t = np.asarray(h.time, dtype=np.float64)
    revs = abs(h.omega) * (t[-1] - t[0]) / (2.0 * math.pi)
    revs = revs if revs > 0.0 else math.nan
    cum = np.cumsum(np.bincount(np.asarray(h.event_frame, dtype=np.int64), minlength=len(t)))
    total = len(h.events)
    return EventCounts(total=total, revolutions=revs, per_revolution=total / revs,
                       per_class=np.bincount(parent, minlength=n + 1)[:n] / revs,
                       cumulative=cum[: len(t)])


def grinding(h: GrindingHistory, classes: SizeClasses) -> Grinding:
    """The grinding kinetics of history ``h`` in ``classes`` (module docstring)."""
    if len(h.time) < 2:
        raise ValueError("the grinding analysis needs at least two frames")
    ef = np.asarray(h.event_frame)
    if len(ef) != len(h.events) or (len(ef) and (ef.min() < 1 or ef.max() >= len(h.time))):
        raise ValueError("event_frame: one frame in 1..F−1 per event")
    parent = classes.classify(h.events.parent_radius)
    if np.any(parent >= classes.n):
        raise ValueError("a broken parent lies below min_radius")
    d = _distribution(h, classes)
    notes = []
    drift = float(np.max(np.abs(d.total / d.total[0] - 1.0)))
    if drift > 1e-9:  # grains + fines should be the initial mass: breakage conserves it
        notes.append(f"grains + fines mass varies by {drift:.2g} of the initial mass")
    return Grinding(classes=classes, distribution=d, rates=_rates(h, classes, d, parent),
                    breakage=_breakage_matrix(h, classes, parent),
                    events=_event_counts(h, parent, classes.n),
                    duration_s=float(d.time[-1] - d.time[0]), notes=tuple(notes))


# -- a run ----------------------------------------------------------------------------------------
def grinding_accumulator() -> GrindingAnalysis:
    """A :class:`GrindingAnalysis` for :class:`~tmill.analysis.statistics.RunStatistics`'s
    ``extra``, silent on a run whose grains do not break (its summary is then unchanged)."""
    return GrindingAnalysis(GrindingOptions(required=False))


@dataclass(frozen=True)
class GrindingOptions:
    """``ratio`` of the geometric radius classes (default √2), or explicit ``edges`` (cm,
    descending; the last one should be the scene's min_radius); ``required``: a run without
    breakage is an error (else the result is None)."""

    ratio: float = SQRT2
    edges: tuple[float, ...] | None = None
    required: bool = True


def grinding_applies(run: Any) -> bool:
    """Whether ``run`` is a variable run with a ``[breakage]`` section (False for ordinary
    runs and for readers that predate breakage)."""
    return bool(getattr(run, "variable", False)) and getattr(run.scene, "breakage",
                                                             None) is not None


def history_of(run: Any, frames: np.ndarray) -> GrindingHistory:
    """The :class:`GrindingHistory` of the analysed ``frames`` (F,) of a variable ``run``
    (``frame(k)`` with ``ids``, ``radius``, ``mass``, ``fines_mass``; ``breakages(start,
    stop)``): the events between consecutive analysed frames."""
    frames = np.asarray(frames, dtype=np.int64)
    parts = [run.breakages(int(a) + 1, int(b) + 1) for a, b in zip(frames[:-1], frames[1:],
                                                                    strict=True)]
    events = Breakages.concat(parts)
    time, ids, radius, mass, fines = [], [], [], [], []
    for k in frames:
        fr = run.frame(int(k))
        if fr.ids is None or fr.mass is None or fr.fines_mass is None:
            raise RunFileError(f"{getattr(run, 'path', 'run')}: frame {k} lacks grain ids, "
                               "masses or fines: not a run with breakage")
        time.append(fr.time)
        ids.append(np.asarray(fr.ids, dtype=np.int64))
        radius.append(np.asarray(fr.radius, dtype=np.float64))
        mass.append(np.asarray(fr.mass, dtype=np.float64))
        fines.append(fr.fines_mass)
    which = np.repeat(np.arange(1, len(frames)), [len(p) for p in parts]).astype(np.int64)
    mill = run.scene.mill
    return GrindingHistory(time=np.array(time), ids=tuple(ids), radius=tuple(radius),
                           mass=tuple(mass), fines_mass=np.array(fines, dtype=np.float64),
                           events=events, event_frame=which,
                           omega=0.0 if mill is None else float(mill.omega))


class GrindingAnalysis:
    """The grinding kinetics of a variable run (module docstring); compute-object style.

    ``GrindingAnalysis.of(run)`` returns the :class:`Grinding`; ``compute(run, start, stop,
    stride)`` (a run or a path) returns self, read :attr:`result` and :meth:`summary`. In a
    statistics pass, ``RunStatistics(extra=[g])`` calls :meth:`begin`, :meth:`add`,
    :meth:`finish`; with ``required=False`` an ordinary run gives no result and no summary.
    """

    def __init__(self, options: GrindingOptions | None = None) -> None:
        self.options = options or GrindingOptions()
        self._result: Grinding | None = None
        self._done = False

    @classmethod
    def of(cls, run: Any, start: int = 0, stop: int | None = None, stride: int = 1,
           options: GrindingOptions | None = None) -> Grinding:
        result = cls(options).compute(run, start, stop, stride).result
        assert result is not None  # required: an ordinary run raised
        return result

    @property
    def result(self) -> Grinding | None:
        if not self._done:
            raise AttributeError("GrindingAnalysis: call compute(run) first")
        return self._result

    def compute(self, run: Any, start: int = 0, stop: int | None = None,
                stride: int = 1) -> GrindingAnalysis:
        own = isinstance(run, (str, os.PathLike))
        if own:
            from tmill.analysis.statistics import open_run

            run = open_run(run)
        try:
            self.begin(run, np.arange(run.n_frames)[start:stop:max(1, stride)], 0.0)
            self.finish()
        finally:
            if own:
                run.close()
        return self

    def begin(self, run: Any, frames: np.ndarray, half_width: float) -> None:
        applies = grinding_applies(run)
        if not applies and self.options.required:
            raise RunFileError(f"{getattr(run, 'path', 'run')}: no grinding to analyse: the "
                               "run's grains do not break (add a [breakage] section)")
        if applies and len(frames) < 2:
            raise RunFileError(f"{getattr(run, 'path', 'run')}: the grinding analysis needs "
                               f"at least two frames (selected {len(frames)})")
        self._run, self._frames = (run if applies else None), np.asarray(frames)

    def add(self, fr: Any) -> None:
        """Nothing per frame: the grains of a variable run are read at :meth:`finish`."""

    def finish(self) -> None:
        self._done = True
        if self._run is not None:
            h = history_of(self._run, self._frames)
            o = self.options
            try:
                classes = (SizeClasses(np.asarray(o.edges)) if o.edges is not None else
                           SizeClasses.geometric(max(float(r.max()) for r in h.radius if len(r)),
                                                 float(self._run.scene.breakage.min_radius),
                                                 o.ratio))
                self._result = grinding(h, classes)
            except ValueError as exc:
                raise RunFileError(f"{getattr(self._run, 'path', 'run')}: grinding analysis: "
                                   f"{exc}") from None
        self._run = None

    def summary(self) -> dict[str, Any]:
        """``{"grinding": …}`` for the run's summary; {} where it does not apply."""
        return {} if self._result is None else {"grinding": grinding_summary(self._result)}


# -- the summary ----------------------------------------------------------------------------------
def grinding_summary(g: Grinding) -> dict[str, Any]:
    """The JSON-ready ``grinding`` dict of ``g`` (cm, s, g, 1/s; lists per class, top first, or
    per frame; the matrices as lists of rows, product class i (fines last) by parent class j)."""
    c, d, r, b, e = g.classes, g.distribution, g.rates, g.breakage, g.events
    return {
        "size_basis": "radius", "unit": "cm", "edges": c.edges.tolist(),
        "min_radius": c.min_radius, "class_centre": c.centre.tolist(),
        "window_s": g.duration_s, "frames": len(d.time), "revolutions": e.revolutions,
        "events": e.total, "events_per_revolution": e.per_revolution,
        "events_per_revolution_by_class": e.per_class.tolist(),
        "rate": r.rate.tolist(), "rate_err": r.rate_err.tolist(),
        "events_by_class": r.events.tolist(), "rate_out": g.rate_out.tolist(),
        "broken_mass": r.broken_mass.tolist(), "exposure_g_s": r.exposure.tolist(),
        "rate_fit": r.fit_rate.tolist(), "rate_fit_err": r.fit_rate_err.tolist(),
        "rate_fit_frames": r.fit_frames.tolist(),
        "breakage_function": b.b.tolist(), "breakage_function_cumulative": b.cumulative.tolist(),
        "parent_events": b.events.tolist(),
        "time": d.time.tolist(), "median_radius": d.median.tolist(),
        "top_class_fraction": d.top_fraction.tolist(),
        "fines_fraction": d.fines_fraction.tolist(), "events_cumulative": e.cumulative.tolist(),
        "mass_total": d.total.tolist(), "notes": list(g.notes),
        # Scalars for a study's results table: the top class's S and the product at the end.
        "rate_top": _first(r.rate), "rate_top_err": _first(r.rate_err),
        "median_radius_first": _first(d.median), "median_radius_last": _last(d.median),
        "fines_fraction_last": _last(d.fines_fraction),
    }


def _first(a: np.ndarray) -> float | None:
    return float(a[0]) if len(a) else None


def _last(a: np.ndarray) -> float | None:
    return float(a[-1]) if len(a) else None


def _num(v: Any, spec: str = ".3g") -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:{spec}}"


def format_grinding(s: dict[str, Any] | None, times: int = 5) -> list[str]:
    """The text summary's lines of a ``grinding`` dict (none without one): events, S_i per
    class (events ± counting error; the fit), r50 at ``times`` frames, the fines."""
    if not s:
        return []
    edges = s["edges"]
    lines = [f"  grinding          {s['events']} breakage events over "
             f"{_num(s['revolutions'])} revolutions ({_num(s['events_per_revolution'])} per "
             f"revolution); {len(edges) - 1} radius classes {edges[0]:.3g} .. {edges[-1]:.3g} cm "
             f"+ fines"]
    for i in range(len(edges) - 1):
        fit = s["rate_fit"][i]
        # "residual s.e.": the residuals of a disappearance plot correlate in time, so this
        # error understates; the counting error of the event-based rate is the one to quote.
        fit = ("n/a" if fit is None or not math.isfinite(fit) else
               f"{fit:.3g} 1/s (residual s.e. {_num(s['rate_fit_err'][i], '.2g')})")
        lines.append(
            f"  S_i {edges[i + 1]:.3g}-{edges[i]:.3g} cm  {_num(s['rate'][i])} ± "
            f"{_num(s['rate_err'][i], '.2g')} 1/s ({s['events_by_class'][i]} events); ln-fit "
            f"{fit}")
    t, med = s["time"], s["median_radius"]
    picks = sorted({round(k * (len(t) - 1) / max(times - 1, 1)) for k in range(times)})
    shown = "; ".join(f"t = {t[k]:.3g} s: {_num(med[k], '.4g')} cm" for k in picks)
    lines.append(f"  median r50        {shown}")
    lines.append(f"  fines             {_num(100 * s['fines_fraction'][0], '.3g')} % → "
                 f"{_num(100 * s['fines_fraction'][-1], '.3g')} % of the mass")
    lines += [f"  note              {n}" for n in s["notes"]]
    return lines
